# Q_f has five components
name: grid-index-out-of-range
grid:
  outer.Q_f[7]: [50.0, 100.0]
