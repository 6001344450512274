# eq. (7) needs alpha1 in (2/3, 1)
name: alpha1-low
observer: {alpha1: 0.6}
