# the inline base is validated like a scenario file
name: invalid-inline-base
base:
  name: inline
  outer: {Nc: -1}
