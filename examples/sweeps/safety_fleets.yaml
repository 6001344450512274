# Safety (docs/safety.md): the 16- and 64-vehicle grids following a figure eight
# (examples/grid16_lemniscate.yaml), 20 random starts each, scheme (a), 120 s.
#
#   auvdmpc sweep examples/sweeps/safety_fleets.yaml --out results/safety_fleets
name: safety-fleets
base: ../grid16_lemniscate.yaml
schemes: [a]
duration: 120.0
grid:
  outer.collision.form: [robust]   # the default; explicit so older revisions run it too
  formation.n_auv: [16, 64]
random:
  count: 20
  seed: 1421
keep_results: false
