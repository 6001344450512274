# weights must be finite
name: nan-weight
outer:
  Q_f: [100.0, .nan, 100.0, 100.0, 100.0]
