# a link-down fault without its time
name: fault-missing-field
faults:
  comm:
    link_down: [{from: 1, to: 2}]
