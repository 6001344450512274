# The paper scenario over an 80 bit/s FSK modem (one 32-byte frame per packet, like a
# WHOI Micro-Modem at rate 0): a 4.2 s slot, a 16.8 s TDMA cycle, so every received plan
# is up to 42 periods old, twice its horizon (docs/communication.md). Collision avoidance
# holds for plans of any age: each vehicle keeps its plan within a box around its last
# broadcast, and past a plan's end everyone continues it along the mission, which the
# vehicle can fly (docs/safety.md "Broadcast commitment").
#
#   auvdmpc run examples/comm/acoustic_80bps.yaml --out results/acoustic_80bps
name: acoustic-80bps
outer:
  collision:
    form: robust        # collision rows robust to the plans' age (docs/safety.md)
    commitment: 0.0     # replaced by the broadcast commitment below
faults:
  comm:
    stale_extrapolation: mission   # past its end a plan moves along the mission
comm:
  channel: acoustic
  commitment: 0.75          # every vehicle keeps its plan within 0.75 m of its last broadcast
  commitment_growth: 0.3    # ... and 0.3 m more per lead after the leads a frame is in flight
  commitment_reserve: 0.25  # its QP keeps 0.25 m of it for the re-anchoring (the fallback's)
  acoustic:
    bit_rate: 80.0
