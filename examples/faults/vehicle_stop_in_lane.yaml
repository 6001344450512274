# Two AUVs in one lane along a straight line at 0.5 m/s, AUV 2 8 m ahead. AUV 2 stops at
# 2 s; AUV 1's slot then runs through it, and collision avoidance (26)-(28) must keep AUV 1
# at least r_s = 3 m away from the drifting vehicle (its broadcast sensed pose).
name: fault-vehicle-stop-in-lane
duration: 60.0
reference: {kind: line, line: {start: [0.0, 0.0, -5.0], velocity: [0.5, 0.0, 0.0]}}
formation: {kind: explicit, n_auv: 2, offsets: [[0.0, 0.0, 0.0], [8.0, 0.0, 0.0]]}
topology: {adjacency: [[0, 1], [1, 0]], hears_leader: [true, true]}
initial: {kind: explicit, eta: [[0.0, 0.0, -5.0, 0.0, 0.0], [8.0, 0.0, -5.0, 0.0, 0.0]]}
faults:
  actuation:
    stop: [{auv: 2, at: 2.0}]
