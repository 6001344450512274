# schemes are a, b and c (Section 4)
name: bad-scheme
schemes: [a, d]
