# observers are unstable above 0.02 s (docs/decisions.md "Observers")
name: plant-step-too-large
plant_step: 0.05
