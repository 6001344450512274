# Safety (docs/safety.md): AUV 2 stops for good at t = 40 s (examples/faults/vehicle_stop.yaml),
# 100 random starts, schemes (a) and (b), 120 s.
#
#   auvdmpc sweep examples/sweeps/safety_vehicle_stop.yaml --out results/safety_stop
name: safety-vehicle-stop
base: ../faults/vehicle_stop.yaml
schemes: [a, b]
duration: 120.0
grid:
  outer.collision.form: [robust]   # the default; explicit so older revisions run it too
random:
  count: 100
  seed: 1417
keep_results: false
