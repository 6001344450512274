# Four REMUS 100 vehicles (Prestero 2001; see auvdmpc.vehicle.remus100) on the paper's helix.
# REMUS thrust is tens of newtons, so the force bounds are its own (PRESET_BOUNDS["remus100"]).
name: remus100-diamond
duration: 300.0
vehicle: {preset: remus100}
outer:
  du_max: [0.2, 0.05, 0.05, 0.05, 0.05]
  du_min: [-0.2, -0.05, -0.05, -0.05, -0.05]
  u_max: [2.0, 0.3, 0.3, 0.1, 0.2]
  u_min: [-2.0, -0.3, -0.3, -0.1, -0.2]
inner:
  du_max: [5.0, 5.0, 5.0, 1.0, 1.0]
  du_min: [-5.0, -5.0, -5.0, -1.0, -1.0]
  tau_max: [20.0, 20.0, 20.0, 5.0, 5.0]
  tau_min: [-10.0, -20.0, -20.0, -5.0, -5.0]
disturbance: {paper_gain: 0.2}   # eq. (65) sized for a 30 kg vehicle
