# the controller period must be positive
name: zero-period
controller_period: 0.0
