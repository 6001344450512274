# Acoustic communication (docs/communication.md "Measured"): the paper's 4 AUVs over a
# 500 bit/s TDMA link with robust collision rows and the broadcast commitment
# (examples/comm/acoustic_500bps.yaml), 50 random starts, scheme (a), 200 s.
#
#   auvdmpc sweep examples/sweeps/comm_500bps.yaml --out results/comm_500bps --workers 1
name: comm-500bps
base: ../comm/acoustic_500bps.yaml
schemes: [a]
duration: 200.0
random:
  count: 50
  seed: 1515
keep_results: true
