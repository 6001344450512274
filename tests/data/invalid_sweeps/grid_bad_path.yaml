# a varied key is a dotted field path
name: grid-bad-path
grid:
  outer..Nc: [5, 6]
