# AUVs 2 and 3 start 2 m apart (r_s = 3 m)
name: initial-too-close
initial:
  kind: explicit
  eta:
    - [10.0, 0.0, -5.0, 0.0, 0.0]
    - [20.0, 0.0, -5.0, 0.0, 0.0]
    - [20.0, 2.0, -5.0, 0.0, 0.0]
    - [30.0, 0.0, -5.0, 0.0, 0.0]
