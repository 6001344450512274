# an unclosed flow sequence
name: invalid-yaml
outer:
  Q_f: [100.0, 100.0, 100.0
  Nc: 5
