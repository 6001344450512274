# integer bounds are integers
name: random-integer-floats
random:
  count: 3
  fields:
    outer.Nc: {integer: [2.5, 8]}
