# tau_min above tau_max in the surge component
name: min-above-max
inner:
  tau_min: [400.0, -500.0, -500.0, -7.0, -10.0]
  tau_max: [300.0, 500.0, 500.0, 7.0, 10.0]
