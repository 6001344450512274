# Each AUV navigates with a USBL (1 Hz, 0.5 m, fixes 0.5 s late), a DVL (5 Hz, 0.01 m/s),
# an AHRS (20 Hz, 0.5 deg, gyro rates 0.001 rad/s) and a depth sensor (5 Hz, 0.05 m); its
# agent, observer and controllers see its navigation filter's estimate, and the formation
# error is measured from the TRUE positions (docs/navigation.md).
#
#   auvdmpc run examples/navigation/usbl_dvl.yaml --out results/usbl_dvl
name: navigation-usbl-dvl
navigation:
  enabled: true
  dvl: {rate: 5.0, sigma: 0.01}
  ahrs: {rate: 20.0, sigma: 0.008726646259971648, rate_sigma: 0.001}   # 0.5 deg
  depth: {rate: 5.0, sigma: 0.05}
  fix: {rate: 1.0, sigma: 0.5, latency: 0.5}
