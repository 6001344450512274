"""The integer codes result.nc logs, named: what the controllers write and the metrics and
plots read (docs/results.md).

Layer 0 (no numba, no solver): :mod:`auvdmpc.mpc.qp` re-exports them for the controllers,
the metrics decode result files with them without importing a controller.
"""

from __future__ import annotations

from enum import IntEnum


class QpStatus(IntEnum):
    """The per-solve code the closed loop logs (``qp_status`` of result.nc)."""

    NOT_RUN = -1
    """No QP in this slot (a stopped vehicle, or the inner slot of scheme (c))."""
    FALLBACK = 0
    """The applied move came from a fallback (:attr:`auvdmpc.mpc.qp.SolveStats.fallback`)."""
    SOLVED = 1
    """The applied move came from the QP."""


class LoopSlot(IntEnum):
    """Which controller a logged solve statistic belongs to (the ``loop`` dimension)."""

    OUTER = 0
    """The outer loop, or the single loop of scheme (c)."""
    INNER = 1
    """The inner loop."""
