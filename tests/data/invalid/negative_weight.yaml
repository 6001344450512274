# weights must be positive (positive definite diagonal)
name: negative-weight
outer:
  Q_n: [100.0, 100.0, -100.0, 10.0, 10.0]
