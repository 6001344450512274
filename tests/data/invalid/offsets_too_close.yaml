# slots closer than r_s = 3 m
name: offsets-too-close
formation:
  kind: explicit
  n_auv: 3
  offsets: [[0, 0, 0], [0, 2, 0], [0, -8, 0]]
