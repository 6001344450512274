# the mass must be positive
name: bad-vehicle-override
vehicle:
  overrides: {mass: -185.0}
