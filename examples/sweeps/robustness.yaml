# Robustness to the disturbance and the model error, with and without collision avoidance:
# 200 draws of the eq. (65) disturbance gain, of the plant/nominal scale (Section 4 uses
# 0.8) and of the initial conditions, schemes (a) and (b): 200 x 2 x 2 = 800 runs of 80 s.
#
#   auvdmpc sweep examples/sweeps/robustness.yaml --out results/robustness
name: robustness
base: paper
schemes: [a, b]
duration: 80.0
collision: [true, false]
random:
  count: 200
  seed: 11
  fields:
    disturbance.paper_gain: {uniform: [0.0, 2.0]}
    uncertainty.scale: {uniform: [0.6, 1.0]}
    outer.collision.margin: {choice: [0.1, 0.2, 0.3]}
