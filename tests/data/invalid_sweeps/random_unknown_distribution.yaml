# distributions: uniform, log_uniform, integer, choice
name: random-unknown-distribution
random:
  count: 3
  fields:
    outer.collision.margin: {gaussian: [0.2, 0.05]}
