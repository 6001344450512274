# four AUVs need four initial poses
name: initial-count
initial:
  kind: explicit
  eta:
    - [10.0, 0.0, -5.0, 0.0, 0.0]
    - [20.0, 0.0, -5.0, 0.0, 0.0]
