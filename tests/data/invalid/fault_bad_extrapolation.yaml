# an unknown extrapolation of stale plans
name: fault-bad-extrapolation
faults:
  comm: {stale_extrapolation: cubic}
