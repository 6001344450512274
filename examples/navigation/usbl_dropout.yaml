# usbl_dvl.yaml with no USBL fix for 60 s (200-260 s, every AUV): the vehicles dead-reckon
# on the DVL, the AHRS and the depth sensor, and the filter's position uncertainty (and
# with it the collision margins) grows until the fixes return (docs/navigation.md).
#
#   auvdmpc run examples/navigation/usbl_dropout.yaml --out results/usbl_dropout
name: navigation-usbl-dropout
navigation:
  enabled: true
  dvl: {rate: 5.0, sigma: 0.01}
  ahrs: {rate: 20.0, sigma: 0.008726646259971648, rate_sigma: 0.001}   # 0.5 deg
  depth: {rate: 5.0, sigma: 0.05}
  fix: {rate: 1.0, sigma: 0.5, latency: 0.5, outages: [[200.0, 260.0]]}
