# seeds are non-negative integers
name: negative-seed
seed: -1
