# n_auv must be an integer
name: wrong-type-n-auv
formation: {kind: line, n_auv: 4.5}
