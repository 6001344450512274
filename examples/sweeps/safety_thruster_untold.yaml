# Safety (docs/safety.md): AUV 1's surge thrust falls to 10 % at t = 30 s without telling the
# controller (examples/faults/thruster_untold.yaml), 100 random starts, schemes (a) and (b).
#
#   auvdmpc sweep examples/sweeps/safety_thruster_untold.yaml --out results/safety_thruster
name: safety-thruster-untold
base: ../faults/thruster_untold.yaml
schemes: [a, b]
duration: 120.0
grid:
  outer.collision.form: [robust]   # the default; explicit so older revisions run it too
random:
  count: 100
  seed: 1418
keep_results: false
