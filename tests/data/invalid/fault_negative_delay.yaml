# a delay cannot be negative
name: fault-negative-delay
faults:
  comm: {delay_periods: -1}
