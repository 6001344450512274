# 30 % of the messages lost on every link (the leader's included), independently.
# A vehicle that misses a plan uses the newest one it holds, shifted by its age and
# extrapolated linearly past its end (faults.comm.stale_extrapolation); stale_neighbours,
# plan_age and leader_age in result.nc say so per period and AUV. See docs/faults.md.
name: fault-comm-loss
duration: 120.0
faults:
  comm: {loss_probability: 0.3}
