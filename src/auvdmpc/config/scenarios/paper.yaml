# The paper's Section 4 scenario (Zhang et al., JMSE 2023, 11, 1897), with the decisions of
# docs/decisions.md. Every field is documented in docs/scenario.md.
name: paper
seed: 47                     # Section 4 ranges; without CA a pair comes within 1.1 m (deepest of seeds 0-49)
duration: 600.0              # s
controller_period: 0.5       # s, T_s of both loops (Table 1)
plant_step: 0.01             # s, RK4 step of the plant; the observers run at this step too

vehicle:
  preset: torpedo            # torpedo | remus100
  overrides: {}              # any VehicleParameters field, e.g. {quadratic_damping: [..5..]}

uncertainty:                 # the true plant versus the nominal model the controllers know
  kind: scale                # none | scale | random
  scale: 0.8                 # plant M, C, D = 0.8 x nominal (Section 4)
  random_relative: 0.2       # for kind: random, +-20 % per coefficient from the seed

disturbance:
  paper: true                # eq. (65)
  paper_gain: 1.0            # multiplies eq. (65)
  current:
    kind: none               # none | constant | gauss_markov
    velocity: [0.0, 0.0, 0.0]     # m/s, earth frame (constant current, or Gauss-Markov mean)
    time_constant: 60.0           # s, Gauss-Markov correlation time
    sigma: 0.05                   # m/s, Gauss-Markov stationary standard deviation
  sensor_noise:
    position_sigma: 0.0      # m (USBL-like)
    attitude_sigma: 0.0      # rad
    velocity_sigma: 0.0      # m/s and rad/s

reference:
  kind: helix                # helix | line | lemniscate | waypoints
  helix: {radius: 30.0, omega: 0.015707963267948967, z0: -3.0, z_rate: -0.05}   # eq. (66)

formation:
  kind: diamond              # diamond | line | wedge | circle | grid | explicit
  n_auv: 4
  spacing: 7.5               # m, for line/wedge/grid; circle radius for circle
  offsets: null              # explicit: list of [x, y, z] per AUV (earth frame)

topology:
  adjacency:                 # a_ij = 1: AUV i hears AUV j (docs/decisions.md "Communication")
    - [0, 0, 0, 1]
    - [1, 0, 0, 0]
    - [0, 1, 0, 0]
    - [0, 0, 1, 0]
  hears_leader: [true, true, true, true]
  exchanges_per_step: 1

initial:
  kind: random               # random | explicit
  x: [10.0, 40.0]
  y: [0.0, 30.0]
  z: [-10.0, 0.0]
  theta: [-0.17453292519943295, 0.17453292519943295]
  psi: [0.0, 3.141592653589793]
  min_separation: 4.0        # m, r_s + 1: a draw closer than this to an earlier AUV is redrawn
  eta: null                  # explicit: list of [x, y, z, theta, psi] per AUV
  nu: null                   # explicit initial body velocities, default zero

scheme: a                    # a: FTESO + dual loop + Laguerre; b: dual loop; c: single loop

observer:
  kind: fteso                # fteso (7) | eso (67) | fteso68 (68)
  compare: [eso, fteso68]    # shadow observers run on the same signals, logged only
  alpha1: 0.75
  beta1: [20.0, 20.0, 20.0, 10.0, 10.0]
  beta2: [160.0, 160.0, 160.0, 80.0, 80.0]
  beta3: [160.0, 160.0, 160.0, 80.0, 80.0]

outer:
  Np: 20
  Nc: 8
  Q_f: [100.0, 100.0, 100.0, 100.0, 100.0]
  Q_n: [100.0, 100.0, 100.0, 10.0, 10.0]
  R: [0.01, 0.01, 0.01, 0.01, 0.01]
  du_max: [0.2, 0.1, 0.2, 0.05, 0.05]
  du_min: [-0.2, -0.1, -0.2, -0.05, -0.05]
  u_max: [1.5, 1.0, 1.0, 0.05, 0.2]
  u_min: [-1.5, -1.0, -1.0, -0.05, -0.2]
  jacobian: plan             # plan (J along the previous plan) | frozen (the paper's (19))
  laguerre: {a: [0.7, 0.7, 0.7, 0.7, 0.7], M: [3, 3, 3, 3, 3]}
  constraint_samples: null   # null: every sample of the horizon
  collision:
    enabled: true
    r_s: 3.0
    r_d: 6.0
    form: robust             # robust (docs/safety.md) | midpoint (docs/decisions.md "Outer loop") | paper (eq. 27)
    margin: 0.2              # midpoint form only
    penalty: 1.0e7
    tube: 0.35               # robust form (docs/safety.md): real path around its plan, m
    anchor: 0.35             # largest ||p(k) - y(k|k-1)||, m
    heading_anchor: 0.04     # rad
    commitment: 0.05         # box half-width per lead around the previous plan, m (0: none)
    pitch_max: 0.5           # rad
    guarantee_leads: 1
    backup_tolerance: 1.0e-3 # m of slack above which the backup decides

inner:
  Np: 10
  Nc: 5
  Q: [10.0, 10.0, 10.0, 10.0, 10.0]
  R: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4]    # docs/decisions.md "Inner loop": Table 1's 0.1 diverges
  du_max: [50.0, 50.0, 100.0, 5.0, 5.0]
  du_min: [-50.0, -50.0, -100.0, -5.0, -5.0]
  tau_max: [300.0, 500.0, 500.0, 7.0, 10.0]
  tau_min: [-200.0, -500.0, -500.0, -7.0, -10.0]
  laguerre: {a: [0.7, 0.7, 0.7, 0.7, 0.7], M: [3, 3, 3, 3, 3]}
  constraint_samples: null
  terminal: {enabled: false, penalty: 1.0e4}

solver:
  backend: daqp              # daqp | qpsolvers:<name> | cvxpy
  max_iterations: 1000
  tolerance: 1.0e-9

output:
  log_every: 10              # plant steps between logged samples (0.1 s)
  compare_observers: true
