# bounds must be finite
name: inf-bound
inner:
  tau_max: [300.0, 500.0, .inf, 7.0, 10.0]
