# twelve AUVs on a 3 m circle are 1.55 m apart
name: circle-too-tight
formation: {kind: circle, n_auv: 12, spacing: 3.0}
