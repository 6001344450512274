# Acoustic communication (docs/communication.md "Measured"): 16 AUVs on the figure eight
# (examples/grid16_lemniscate.yaml) over a 1000 bit/s TDMA link, robust collision rows,
# the broadcast commitment and plans continued along the mission, 50 random starts,
# scheme (a), 150 s.
#
#   auvdmpc sweep examples/sweeps/comm_grid16.yaml --out results/comm_grid16 --workers 1
name: comm-grid16
base: ../grid16_lemniscate.yaml
schemes: [a]
duration: 150.0
grid:
  outer.collision.form: [robust]
  outer.collision.commitment: [0.0]
  faults.comm.stale_extrapolation: [mission]
  comm:
    - channel: acoustic
      commitment: 0.75
      commitment_growth: 0.3
      commitment_reserve: 0.25
      acoustic: {bit_rate: 1000.0}
random:
  count: 50
  seed: 1515
keep_results: true
