"""auvdmpc: distributed dual closed-loop MPC formation control of AUV fleets.

Implements Zhang, Yan, Zhou and Yue, "Distributed Dual Closed-Loop Model Predictive
Formation Control for Collision-Free Multi-AUV System Subject to Compound Disturbances",
J. Mar. Sci. Eng. 2023, 11(10), 1897, and goes beyond it (any fleet size, formation,
graph and reference; sweeps; faults).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("auvdmpc")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = ["__version__"]
