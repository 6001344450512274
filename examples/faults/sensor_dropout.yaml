# No position fix for AUV 1 between 40 s and 50 s: it holds its last fix (attitude and
# velocity keep working); position_fix_age in result.nc counts the periods without one.
name: fault-sensor-dropout
duration: 120.0
faults:
  sensing:
    dropout: {start: 40.0, end: 50.0, auv: 1}
