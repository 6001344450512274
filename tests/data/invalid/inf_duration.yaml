# the duration must be finite
name: inf-duration
duration: .inf
