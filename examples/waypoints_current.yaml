# A line of three AUVs along a lawn-mower survey with smoothed corners, in a Gauss-Markov
# ocean current, with USBL-like position noise.
name: survey-current
duration: 400.0
formation: {kind: line, n_auv: 3, spacing: 8.0}
reference:
  kind: waypoints
  waypoints:
    points: [[0, 0, -10], [120, 0, -10], [120, 40, -10], [0, 40, -10]]
    speed: 0.5
    corner_radius: 10.0
initial: {x: [-20.0, 10.0], y: [-15.0, 15.0], z: [-15.0, -5.0]}
disturbance:
  current: {kind: gauss_markov, velocity: [0.1, 0.05, 0.0], sigma: 0.05, time_constant: 120.0}
  sensor_noise: {position_sigma: 0.05, attitude_sigma: 0.002, velocity_sigma: 0.005}
