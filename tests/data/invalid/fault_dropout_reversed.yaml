# a dropout that ends before it starts
name: fault-dropout-reversed
faults:
  sensing:
    dropout: {start: 50.0, end: 40.0}
