# the grid sets the whole Q_f, the random draws one of its components
name: overlapping-fields
grid:
  outer.Q_f:
    - [50.0, 50.0, 50.0, 50.0, 50.0]
random:
  count: 2
  fields:
    outer.Q_f[0]: {uniform: [10.0, 20.0]}
