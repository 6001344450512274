# uniform draws floats; outer.Nc is an integer (use {integer: [3, 5]}); every draw is validated
name: random-draw-invalid
random:
  count: 3
  fields:
    outer.Nc: {uniform: [3, 5]}
