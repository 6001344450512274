# Every message (the leader's included) arrives 4 controller periods (2 s) late.
name: fault-comm-delay
duration: 120.0
faults:
  comm: {delay_periods: 4}
