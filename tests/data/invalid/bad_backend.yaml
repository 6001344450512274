# unknown solver backend
name: bad-backend
solver: {backend: osqp}
