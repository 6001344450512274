# Safety (docs/safety.md): 2000 fresh random starts from the Section 4 ranges, 120 s each,
# schemes (a), (b) and (c), collision avoidance on, robust form.
# Acceptance: no run below r_s, no bound violation, every run settles (< 0.5 m).
#
#   auvdmpc sweep examples/sweeps/safety_fresh_starts.yaml --out results/safety_fresh
#
# 6000 runs; keep_results: false keeps only each run's metrics.json.
name: safety-fresh-starts
base: paper
schemes: [a, b, c]
duration: 120.0
grid:
  outer.collision.form: [robust]   # the default; explicit so older revisions run it too
random:
  count: 2000
  seed: 1414
keep_results: false
