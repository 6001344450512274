# uniform needs low < high
name: random-uniform-reversed
random:
  count: 3
  fields:
    outer.collision.margin: {uniform: [0.3, 0.1]}
