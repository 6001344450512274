# the same key twice
name: duplicate-key
outer:
  Np: 20
outer:
  Nc: 5
