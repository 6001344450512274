# a Laguerre block needs both a and M
name: missing-laguerre-m
outer:
  laguerre: {a: [0.7, 0.7, 0.7, 0.7, 0.7]}
