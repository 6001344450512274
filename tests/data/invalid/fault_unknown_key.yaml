# misspelt fault field
name: fault-unknown-key
faults:
  comm: {loss_probabilty: 0.1}
