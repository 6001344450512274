# Safety (docs/safety.md): the true plant at 60 % of the nominal M, C, D (Section 4 uses
# 80 %), 100 random starts, schemes (a) and (b), 120 s.
#
#   auvdmpc sweep examples/sweeps/safety_model.yaml --out results/safety_model
name: safety-model
base: paper
schemes: [a, b]
duration: 120.0
grid:
  outer.collision.form: [robust]   # the default; explicit so older revisions run it too
  uncertainty.scale: [0.6]
random:
  count: 100
  seed: 1420
keep_results: false
