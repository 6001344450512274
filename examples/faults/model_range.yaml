# The full Munk moments (docs/decisions.md "Vehicle"): they exceed the pitch moment bound and the
# vehicles pitch towards 90 degrees, where J(eta) of eq. (3) is singular. The run stops at
# |theta| >= 80 deg, writes what it has marked incomplete with the reason, and
# `auvdmpc run` exits with status 3.
name: fault-model-range
duration: 120.0
vehicle:
  overrides: {munk_moment: true}
