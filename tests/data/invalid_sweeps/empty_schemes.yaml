# at least one scheme
name: empty-schemes
schemes: []
