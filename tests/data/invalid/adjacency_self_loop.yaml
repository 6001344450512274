# AUV 2 hears itself
name: adjacency-self-loop
topology:
  adjacency:
    - [0, 0, 0, 1]
    - [1, 1, 0, 0]
    - [0, 1, 0, 0]
    - [0, 0, 1, 0]
