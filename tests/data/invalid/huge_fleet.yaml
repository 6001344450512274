# a million AUVs do not fit in memory
name: huge-fleet
formation: {kind: grid, n_auv: 1000000}
