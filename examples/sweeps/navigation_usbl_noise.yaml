# USBL noise 0.1, 0.5, 1 and 2 m on examples/navigation/usbl_dvl.yaml, each over 20 random
# initial conditions (Section 4 ranges), scheme (a): 4 x 20 = 80 runs of 600 s
# (docs/navigation.md).
#
#   auvdmpc sweep examples/sweeps/navigation_usbl_noise.yaml --out results/usbl_noise
name: navigation-usbl-noise
base: ../navigation/usbl_dvl.yaml
schemes: [a]
grid:
  navigation.fix.sigma: [0.1, 0.5, 1.0, 2.0]
random:
  count: 20
  seed: 3
