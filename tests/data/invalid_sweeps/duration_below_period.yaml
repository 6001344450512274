# the duration must hold at least one controller period (0.5 s)
name: duration-below-period
duration: 0.2
