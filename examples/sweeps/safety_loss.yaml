# Safety (docs/safety.md): half of the messages lost on every link, independently
# (burst_length 1) and in bursts of 10, 100 random starts each, schemes (a) and (b), 120 s.
#
#   auvdmpc sweep examples/sweeps/safety_loss.yaml --out results/safety_loss
name: safety-loss
base: paper
schemes: [a, b]
duration: 120.0
grid:
  outer.collision.form: [robust]   # the default; explicit so older revisions run it too
  faults.comm.loss_probability: [0.5]
  faults.comm.burst_length: [1, 10]
random:
  count: 100
  seed: 1416
keep_results: false
