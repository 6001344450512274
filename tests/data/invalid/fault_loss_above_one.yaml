# a probability above 1
name: fault-loss-above-one
faults:
  comm: {loss_probability: 1.5}
