# at least one draw
name: random-count-zero
random:
  count: 0
