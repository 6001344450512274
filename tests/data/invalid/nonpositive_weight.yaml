# weights must be positive (positive definite diagonal)
name: nonpositive-weight
inner:
  R: [1.0e-4, 0.0, 1.0e-4, 1.0e-4, 1.0e-4]
