# a flag must be true or false, not a string
name: wrong-type-bool
disturbance: {paper: "maybe"}
