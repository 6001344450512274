# four AUVs need four offsets
name: offsets-count
formation:
  kind: explicit
  n_auv: 4
  offsets: [[0, 0, 0], [0, 8, 0], [0, -8, 0]]
