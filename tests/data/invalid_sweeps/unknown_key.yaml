# a misspelt top-level key
name: unknown-key
schemse: [a, b]
