# the diamond is defined for four AUVs
name: diamond-five
formation: {kind: diamond, n_auv: 5}
