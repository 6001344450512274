# tau has five components, 0..4
name: fault-degrade-dof
faults:
  actuation:
    degrade: [{auv: 1, dof: 5, fraction: 0.5, at: 10.0}]
