# the velocity bounds must contain 0 (the AUVs start at rest)
name: bounds-exclude-zero
outer:
  u_min: [0.5, -1.0, -1.0, -0.05, -0.2]
