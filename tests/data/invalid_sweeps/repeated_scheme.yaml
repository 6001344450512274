# each scheme once
name: repeated-scheme
schemes: [a, b, a]
