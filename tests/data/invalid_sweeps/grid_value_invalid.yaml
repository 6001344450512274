# every grid value is validated against the base scenario before the sweep starts
name: grid-value-invalid
grid:
  outer.Nc: [8, 0]
