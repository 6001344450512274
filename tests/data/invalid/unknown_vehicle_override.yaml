# overrides must name VehicleParameters fields
name: unknown-vehicle-override
vehicle:
  overrides: {mas: 200.0}
