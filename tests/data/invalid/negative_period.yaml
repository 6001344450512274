# periods are positive
name: negative-period
controller_period: -0.5
