"""auvdmpc: distributed dual closed-loop MPC formation control of AUV fleets.

Implements Zhang, Yan, Zhou and Yue, "Distributed Dual Closed-Loop Model Predictive
Formation Control for Collision-Free Multi-AUV System Subject to Compound Disturbances",
J. Mar. Sci. Eng. 2023, 11(10), 1897, and goes beyond it (any fleet size, formation,
graph and reference; sweeps; faults).

The short API::

    import auvdmpc
    run = auvdmpc.simulate(auvdmpc.builtin_scenario("paper"), scheme="a")
    run.dataset, run.metrics
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

try:
    __version__ = version("auvdmpc")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

if TYPE_CHECKING:
    from auvdmpc.config import Scenario, builtin_scenario, load_scenario
    from auvdmpc.experiments.runner import RunResult, simulate, write_run
    from auvdmpc.results import load_result

# Imported lazily so that `auvdmpc --help` and `auvdmpc validate` start fast.
_LAZY = {
    "Scenario": "auvdmpc.config",
    "builtin_scenario": "auvdmpc.config",
    "load_scenario": "auvdmpc.config",
    "RunResult": "auvdmpc.experiments.runner",
    "simulate": "auvdmpc.experiments.runner",
    "write_run": "auvdmpc.experiments.runner",
    "load_result": "auvdmpc.results",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'auvdmpc' has no attribute {name!r}")


__all__ = [
    "RunResult",
    "Scenario",
    "__version__",
    "builtin_scenario",
    "load_result",
    "load_scenario",
    "simulate",
    "write_run",
]
