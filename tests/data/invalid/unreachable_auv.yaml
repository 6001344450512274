# only AUV 1 hears the leader and nobody hears AUV 2, so AUVs 3 and 4 are cut off
name: unreachable-auv
topology:
  adjacency:
    - [0, 0, 0, 0]
    - [1, 0, 0, 0]
    - [0, 0, 0, 1]
    - [0, 0, 1, 0]
  hears_leader: [true, false, false, false]
