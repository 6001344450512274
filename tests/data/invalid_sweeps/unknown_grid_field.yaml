# a typo in a varied path fails before anything runs, with a suggestion
name: unknown-grid-field
grid:
  outer.Ncc: [4, 5]
