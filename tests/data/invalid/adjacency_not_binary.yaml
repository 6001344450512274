# adjacency entries are 0 or 1
name: adjacency-not-binary
topology:
  adjacency:
    - [0, 0, 0, 2]
    - [1, 0, 0, 0]
    - [0, 1, 0, 0]
    - [0, 0, 1, 0]
