# The dropout of sensor_dropout.yaml, but AUV 1 dead-reckons its position from its
# measured velocity and attitude (eq. (3)) instead of holding its last fix.
name: fault-sensor-dropout-dr
duration: 120.0
faults:
  sensing:
    dropout: {start: 40.0, end: 50.0, auv: 1, mode: dead_reckoning}
