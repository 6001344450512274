# a grid field needs at least one value
name: empty-grid-values
grid:
  outer.Nc: []
