# a weight vector given as text
name: wrong-type-vector
outer:
  Q_f: "100 100 100 100 100"
