# one hears_leader entry per AUV
name: hears-leader-length
topology:
  hears_leader: [true, true, true]
