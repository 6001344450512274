# grid values are lists
name: grid-not-list
grid:
  outer.Nc: 5
