# Safety (docs/safety.md): twice the eq. (65) disturbance, 100 random starts, schemes (a)
# and (b), 120 s.
#
#   auvdmpc sweep examples/sweeps/safety_disturbance.yaml --out results/safety_disturbance
name: safety-disturbance
base: paper
schemes: [a, b]
duration: 120.0
grid:
  outer.collision.form: [robust]   # the default; explicit so older revisions run it too
  disturbance.paper_gain: [2.0]
random:
  count: 100
  seed: 1419
keep_results: false
