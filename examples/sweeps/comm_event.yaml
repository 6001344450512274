# Acoustic communication (docs/communication.md "Measured"): the paper's 4 AUVs on the
# ideal channel, event-triggered at 0.3 m with a heartbeat every 10 periods
# (examples/comm/event_triggered.yaml), robust collision rows, 50 random starts, 200 s.
#
#   auvdmpc sweep examples/sweeps/comm_event.yaml --out results/comm_event --workers 1
name: comm-event
base: ../comm/event_triggered.yaml
schemes: [a]
duration: 200.0
grid:
  outer.collision.form: [robust]
random:
  count: 50
  seed: 1515
keep_results: true
