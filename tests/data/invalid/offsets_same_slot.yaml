# two AUVs on one slot
name: offsets-same-slot
formation:
  kind: explicit
  n_auv: 4
  offsets: [[0, 0, 0], [0, 8, 0], [0, -8, 0], [0, 8, 0]]
