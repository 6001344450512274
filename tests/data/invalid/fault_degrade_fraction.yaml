# a remaining fraction above 1
name: fault-degrade-fraction
faults:
  actuation:
    degrade: [{auv: 1, dof: 0, fraction: 1.5, at: 10.0}]
