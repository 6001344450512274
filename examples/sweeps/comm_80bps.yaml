# Acoustic communication (docs/communication.md "Keeping r_s over slow links"): the paper's
# 4 AUVs over an 80 bit/s TDMA link with robust collision rows, the broadcast commitment and
# plans continued along the mission (examples/comm/acoustic_80bps.yaml), 50 random starts,
# scheme (a), 250 s (the formation error is judged after 200 s).
#
#   auvdmpc sweep examples/sweeps/comm_80bps.yaml --out results/comm_80bps --workers 1
name: comm-80bps
base: ../comm/acoustic_80bps.yaml
schemes: [a]
duration: 250.0
random:
  count: 50
  seed: 1515
keep_results: true
