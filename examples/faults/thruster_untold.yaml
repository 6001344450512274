# The same surge fault as thruster_told.yaml, but the controller is not told: it keeps
# commanding up to the nominal bounds and the plant clips (tau_cmd versus tau in result.nc);
# the observer sees the missing force as part of the disturbance.
name: fault-thruster-untold
duration: 120.0
faults:
  actuation:
    degrade: [{auv: 1, dof: 0, fraction: 0.1, at: 30.0, controller_told: false}]
