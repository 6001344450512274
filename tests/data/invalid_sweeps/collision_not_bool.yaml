# collision settings are true/false
name: collision-not-bool
collision: [1, 0]
