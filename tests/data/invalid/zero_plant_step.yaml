# the plant step is positive
name: zero-plant-step
plant_step: 0.0
