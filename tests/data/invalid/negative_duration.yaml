# the simulated time must be positive
name: negative-duration
duration: -60.0
