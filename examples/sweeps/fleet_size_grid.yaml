# Fleet size: 2 to 12 AUVs on a circle of radius 10 m around the virtual leader (the
# diamond of Section 4 is defined for four), default ring graph of each N, each size over
# 20 random initial conditions (Section 4 ranges), schemes (a) and (b):
# 5 x 20 x 2 = 200 runs of 120 s.
#
#   auvdmpc sweep examples/sweeps/fleet_size_grid.yaml --out results/fleet
name: fleet-size-grid
base:
  name: fleet-circle
  formation: {kind: circle, n_auv: 4, spacing: 10.0}
schemes: [a, b]
duration: 120.0
grid:
  formation.n_auv: [2, 4, 6, 8, 12]
random:
  count: 20
  seed: 7
