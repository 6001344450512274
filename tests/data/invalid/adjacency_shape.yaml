# a 3 x 3 adjacency for four AUVs
name: adjacency-shape
topology:
  adjacency:
    - [0, 0, 1]
    - [1, 0, 0]
    - [0, 1, 0]
