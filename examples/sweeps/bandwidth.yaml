# Bandwidth: the paper scenario over the ideal channel and acoustic TDMA links of 5000,
# 1000, 500, 200 and 80 bit/s, each periodic and event-triggered at 0.3 m and 1.0 m
# (heartbeat every 10 periods), over 50 random initial conditions: 18 x 50 = 900 runs of
# 600 s (docs/communication.md).
#
#   auvdmpc sweep examples/sweeps/bandwidth.yaml --out results/bandwidth
#   python -m auvdmpc.comm_figure results/bandwidth/summary.csv bandwidth.png \
#       --group comm.trigger.threshold
name: bandwidth
base: paper
schemes: [a]
duration: 600.0
keep_results: false
grid:
  comm:
    - {channel: ideal, trigger: {threshold: 0.0, max_silence: 10}}
    - {channel: ideal, trigger: {threshold: 0.3, max_silence: 10}}
    - {channel: ideal, trigger: {threshold: 1.0, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 5000.0}, trigger: {threshold: 0.0, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 5000.0}, trigger: {threshold: 0.3, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 5000.0}, trigger: {threshold: 1.0, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 1000.0}, trigger: {threshold: 0.0, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 1000.0}, trigger: {threshold: 0.3, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 1000.0}, trigger: {threshold: 1.0, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 500.0}, trigger: {threshold: 0.0, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 500.0}, trigger: {threshold: 0.3, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 500.0}, trigger: {threshold: 1.0, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 200.0}, trigger: {threshold: 0.0, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 200.0}, trigger: {threshold: 0.3, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 200.0}, trigger: {threshold: 1.0, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 80.0}, trigger: {threshold: 0.0, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 80.0}, trigger: {threshold: 0.3, max_silence: 10}}
    - {channel: acoustic, acoustic: {bit_rate: 80.0}, trigger: {threshold: 1.0, max_silence: 10}}
random:
  count: 50
  seed: 15
  vary_seed: true
