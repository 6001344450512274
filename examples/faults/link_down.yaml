# AUV 2 stops hearing AUV 1 at 30 s, and AUV 3 stops hearing the virtual leader at 60 s:
# AUV 2 keeps only the leader term of eq. (30); AUV 3 follows the last leader plan it got,
# extrapolated, and its neighbour AUV 2.
name: fault-link-down
duration: 120.0
faults:
  comm:
    link_down:
      - {from: 1, to: 2, at: 30.0}
      - {from: 0, to: 3, at: 60.0}
