# there is no AUV 7 in a fleet of four
name: fault-unknown-auv
faults:
  actuation:
    degrade:
      - {auv: 7, dof: 0, fraction: 0.5, at: 100.0}
