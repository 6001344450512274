# the Laguerre pole must be in [0, 1)
name: laguerre-a-one
outer:
  laguerre: {a: [0.7, 1.0, 0.7, 0.7, 0.7], M: [3, 3, 3, 3, 3]}
