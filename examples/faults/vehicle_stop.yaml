# AUV 2 stops completely at 40 s and drifts. It broadcasts its sensed pose as a constant
# plan marked inactive: the others keep clear of it (collision avoidance) and no longer
# follow it (AUV 3, which heard only AUV 2 and the leader, keeps the leader term).
name: fault-vehicle-stop
duration: 120.0
faults:
  actuation:
    stop: [{auv: 2, at: 40.0}]
