# 1000 random initial conditions from the paper's Section 4 ranges, schemes (a), (b), (c).
#
# Each draw gets its own scenario seed (random.vary_seed), which draws the initial poses
# from the base scenario's `initial` ranges: x in [10, 40] m, y in [0, 30] m, z in [-10, 0] m,
# theta in [-pi/18, pi/18], psi in [0, pi], nu = 0, an AUV closer than r_s + 1 m to an
# earlier one drawn again (docs/decisions.md "Simulation"). Draw k is the same initial
# condition for the three schemes, so they are compared pairwise.
#
#   auvdmpc sweep examples/sweeps/initial_conditions_1000.yaml --out results/ic1000
#
# 3000 runs of 80 s (about 0.5 s each on one core). Every run writes its result.nc (about
# 1 MB); set keep_results: false to keep only the metrics.
name: initial-conditions-1000
base: paper
schemes: [a, b, c]
duration: 80.0
random:
  count: 1000
  seed: 2023
  vary_seed: true
