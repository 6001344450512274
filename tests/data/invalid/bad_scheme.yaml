# schemes are a, b and c
name: bad-scheme
scheme: d
