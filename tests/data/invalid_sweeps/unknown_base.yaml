# neither a file next to this one nor a builtin scenario
name: unknown-base
base: papr
