# Safety (docs/safety.md): plans 1, 2, 4 and 8 s old (every message delayed by 2, 4, 8 or 16
# controller periods), 100 random starts each, schemes (a) and (b), 120 s.
# Acceptance: no run below r_s; the summary gives the settling time and steady error.
#
#   auvdmpc sweep examples/sweeps/safety_delay.yaml --out results/safety_delay
name: safety-delay
base: paper
schemes: [a, b]
duration: 120.0
grid:
  outer.collision.form: [robust]   # the default; explicit so older revisions run it too
  faults.comm.delay_periods: [2, 4, 8, 16]
random:
  count: 100
  seed: 1415
keep_results: false
