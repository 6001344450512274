# Sixteen AUVs in a 4 x 4 grid following a figure eight, each hearing its two ring
# neighbours; collision avoidance on.
name: grid16-lemniscate
duration: 300.0
formation: {kind: grid, n_auv: 16, spacing: 8.0}
reference:
  kind: lemniscate
  lemniscate: {a: 60.0, omega: 0.01, center: [0.0, 0.0, -20.0]}
initial: {x: [-40.0, 40.0], y: [-40.0, 40.0], z: [-30.0, -10.0]}
