# AUV 1's surge force X drops to 10 % of its bounds (30 N forward, where the helix needs about 44 N) at 30 s, and its controller is told:
# the inner loop is rebuilt with the reduced bounds (39).
name: fault-thruster-told
duration: 120.0
faults:
  actuation:
    degrade: [{auv: 1, dof: 0, fraction: 0.1, at: 30.0, controller_told: true}]
