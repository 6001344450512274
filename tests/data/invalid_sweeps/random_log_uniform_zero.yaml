# log_uniform needs a positive low bound
name: random-log-uniform-zero
random:
  count: 3
  fields:
    disturbance.paper_gain: {log_uniform: [0.0, 2.0]}
