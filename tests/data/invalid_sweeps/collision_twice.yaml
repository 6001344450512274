# 'collision' sets outer.collision.enabled, which the grid varies as well
name: collision-twice
collision: [true, false]
grid:
  outer.collision.enabled: [true]
