# random.vary_seed (the default) already gives every draw its own seed
name: seed-varied-twice
grid:
  seed: [1, 2, 3]
random:
  count: 4
