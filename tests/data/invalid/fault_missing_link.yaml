# AUV 3 does not hear AUV 1 in the default ring
name: fault-missing-link
faults:
  comm:
    link_down:
      - {from: 1, to: 3, at: 50.0}
