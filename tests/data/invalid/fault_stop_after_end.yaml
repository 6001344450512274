# a fault after the end of the run
name: fault-stop-after-end
duration: 100.0
faults:
  actuation:
    stop: [{auv: 2, at: 150.0}]
