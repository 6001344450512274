# a grid value listed twice would run the same runs twice
name: grid-repeated-value
grid:
  outer.Nc: [5, 8, 5]
