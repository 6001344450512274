# The paper scenario over a 500 bit/s acoustic modem, TDMA, one 32-byte plan frame per
# packet (docs/communication.md): 64 header bits, 0.1 s guard, a 150 m propagation guard,
# so a 0.84 s slot and a 3.36 s cycle for the 4 AUVs. The leader's reference is the
# mission loaded before the dive. Collision avoidance holds for plans of any age: each vehicle
# keeps its plan within a box around its last broadcast, and past a plan's end everyone
# continues it along the mission (docs/safety.md "Broadcast commitment").
#
#   auvdmpc run examples/comm/acoustic_500bps.yaml --out results/acoustic_500bps
name: acoustic-500bps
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
    bit_rate: 500.0
