# Acoustic communication (docs/communication.md "Measured"): the paper's 4 AUVs over a
# 80 bit/s TDMA link with robust collision rows (the age model)
# (examples/comm/acoustic_80bps.yaml), 50 random starts, scheme (a), 200 s.
#
#   auvdmpc sweep examples/sweeps/comm_80bps.yaml --out results/comm_80bps --workers 1
name: comm-80bps
base: ../comm/acoustic_80bps.yaml
schemes: [a]
duration: 200.0
random:
  count: 50
  seed: 1515
keep_results: true
