# 0.5 s / 0.015 s is not an integer
name: plant-step-not-dividing
plant_step: 0.015
