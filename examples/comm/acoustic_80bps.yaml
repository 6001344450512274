# The paper scenario over an 80 bit/s FSK modem (one 32-byte frame per packet, like a
# WHOI Micro-Modem at rate 0): a 4.2 s slot, a 16.8 s TDMA cycle, so every received plan
# is up to 40 periods old, twice its horizon (docs/communication.md).
#
#   auvdmpc run examples/comm/acoustic_80bps.yaml --out results/acoustic_80bps
name: acoustic-80bps
outer:
  collision:
    form: robust        # collision rows robust to the plans' age (docs/safety.md); the
                        # broadcast commitment is not used here: at 80 bit/s its box cannot be
                        # kept (docs/communication.md "Measured with the broadcast commitment")
comm:
  channel: acoustic
  acoustic:
    bit_rate: 80.0
