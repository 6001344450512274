# a range [lo, hi] needs lo <= hi
name: random-range-reversed
initial:
  y: [30.0, 0.0]
