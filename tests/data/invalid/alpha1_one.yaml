# the interval (2/3, 1) is open
name: alpha1-one
observer: {alpha1: 1.0}
