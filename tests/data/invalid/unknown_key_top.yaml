# misspelt section
name: unknown-key-top
outr:
  Np: 20
