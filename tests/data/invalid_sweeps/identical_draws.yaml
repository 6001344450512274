# no random field and no per-draw seed: the three draws would be the same run
name: identical-draws
random:
  count: 3
  vary_seed: false
