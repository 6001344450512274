# name is required
schemes: [a]
