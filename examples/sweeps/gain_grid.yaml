# Gain grid: outer-loop formation weight Q_f times inner-loop input weight R_i2 (Table 1 and
# docs/decisions.md "Inner loop"), each point over 10 random initial conditions (Section 4
# ranges), schemes (a) and (b): 3 x 3 x 10 x 2 = 180 runs of 120 s.
#
#   auvdmpc sweep examples/sweeps/gain_grid.yaml --out results/gains
name: gain-grid
base: paper
schemes: [a, b]
duration: 120.0
grid:
  outer.Q_f:
    - [50.0, 50.0, 50.0, 50.0, 50.0]
    - [100.0, 100.0, 100.0, 100.0, 100.0]     # Table 1
    - [200.0, 200.0, 200.0, 200.0, 200.0]
  inner.R:
    - [1.0e-5, 1.0e-5, 1.0e-5, 1.0e-5, 1.0e-5]
    - [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4]  # the shipped paper scenario
    - [1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3]
random:
  count: 10
  seed: 1
