# the Laguerre pole must be in [0, 1)
name: laguerre-a-negative
inner:
  laguerre: {a: [0.7, 0.7, -0.1, 0.7, 0.7], M: [3, 3, 3, 3, 3]}
