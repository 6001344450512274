"""The integer codes result.nc logs, named: what the controllers write and the metrics and
plots read (docs/results.md).

Layer 0 (no numba, no solver): :mod:`auvdmpc.mpc.qp` re-exports the solve codes and
:mod:`auvdmpc.mpc.safety` the safety actions for the controllers; the metrics decode
result files with them without importing a controller.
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
    RELAXED = 2
    """The applied move came from the QP, solved a second time at DAQP's own primal
    tolerance after the first solve stopped without an answer
    (:data:`auvdmpc.mpc.qp.RELAXED_PRIMAL_TOLERANCE`)."""


class LoopSlot(IntEnum):
    """Which controller a logged solve statistic belongs to (the ``loop`` dimension)."""

    OUTER = 0
    """The outer loop, or the single loop of scheme (c)."""
    INNER = 1
    """The inner loop."""


class SafetyAction(IntEnum):
    """What the safety layer did in one period (result.nc ``safety_backup``)."""

    NONE = 0
    """The robust rows held (slack within tolerance)."""
    BEST_EFFORT = 1
    """They could not all hold; the QP's plan (it minimises the largest violation) was kept
    because it was at least as safe as braking."""
    BRAKE = 2
    """They could not all hold and the braking plan was safer: it was applied."""
    UNCOMMITTED = 3
    """The QP failed and the fallback plan (the previous plan's moves replayed) breaks the
    commitment A4: the neighbours' committed radii do not cover this period (a breach of
    A4, counted as such)."""
    BRAKE_UNCOMMITTED = 4
    """As :attr:`BRAKE`, and the braking plan leaves the commitment box (A4): applied, as
    the safer of the two, and counted as a breach of A4 (docs/safety.md "When the rows
    cannot hold")."""


#: The safety actions that apply the braking plan (``safety_brake_periods``).
BRAKING_ACTIONS = (SafetyAction.BRAKE, SafetyAction.BRAKE_UNCOMMITTED)
#: The safety actions whose plan breaks the commitment A4 (``commitment_breaks``).
A4_BREACHES = (SafetyAction.UNCOMMITTED, SafetyAction.BRAKE_UNCOMMITTED)
