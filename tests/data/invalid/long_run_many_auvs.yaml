# 1000 AUVs logged every plant step for 600 s need far more than 8 GB
name: long-run-many-auvs
formation: {kind: grid, n_auv: 1000}
output: {log_every: 1}
initial:
  x: [0.0, 2000.0]
  y: [0.0, 2000.0]
