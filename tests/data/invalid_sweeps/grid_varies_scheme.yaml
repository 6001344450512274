# schemes are listed under 'schemes', not varied as a field
name: grid-varies-scheme
grid:
  scheme: [a, b]
