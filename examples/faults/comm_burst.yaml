# 30 % of the messages lost in bursts of 10 (5 s without news on a link).
name: fault-comm-burst
duration: 120.0
faults:
  comm: {loss_probability: 0.3, burst_length: 10}
