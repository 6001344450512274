# misspelt field inside a section
name: unknown-key-nested
outer:
  Ncc: 5
