# The paper scenario on the ideal channel with event-triggered broadcasting: a vehicle
# sends its plan only when what the others reconstruct from its last message (shifted by
# its age, continued linearly) is more than 0.3 m off anywhere on the horizon, or after
# 10 silent periods (docs/communication.md "Event trigger").
#
#   auvdmpc run examples/comm/event_triggered.yaml --out results/event_triggered
name: event-triggered
comm:
  channel: ideal
  trigger:
    threshold: 0.3
    max_silence: 10
