# USBL-like position noise (0.5 m) and DVL-like velocity noise (0.02 m/s) on every AUV.
name: fault-sensor-noise
duration: 120.0
faults:
  sensing: {position_sigma: 0.5, velocity_sigma: 0.02}
