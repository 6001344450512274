# a 5-vector with four entries
name: short-vector
outer:
  u_max: [1.5, 1.0, 1.0, 0.05]
