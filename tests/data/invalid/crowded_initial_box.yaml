# 200 AUVs at least 4 m apart cannot be drawn in a 10 m box
name: crowded-initial-box
formation: {kind: grid, n_auv: 200}
initial:
  x: [0.0, 10.0]
  y: [0.0, 10.0]
  z: [-5.0, 0.0]
