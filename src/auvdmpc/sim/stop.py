"""Why a closed-loop run ended, as a type (the logs' ``reason`` text says it for people).

Code asks a reason what it is (``stop.interrupted``, ``stop.diverged``) instead of matching
the text: the text is kept for result.nc's ``reason`` attribute and for messages, the
:class:`StopReason` for decisions (the CLI's exit status, what ``reproduce`` keeps). This
module imports nothing heavy, so the CLI can use it before a run starts.
"""

from __future__ import annotations

from enum import StrEnum


class StopReason(StrEnum):
    """How :func:`auvdmpc.sim.closed_loop.run_closed_loop` ended (docs/faults.md)."""

    COMPLETED = "completed"
    """The run reached its duration."""
    STOP_REQUESTED = "stop_requested"
    """The ``should_stop`` callback asked the run to stop (reason text ``interrupted``)."""
    CTRL_C = "ctrl_c"
    """KeyboardInterrupt (reason text ``interrupted (Ctrl-C)``)."""
    NOT_FINITE = "not_finite"
    """A vehicle's state became NaN or infinite."""
    PITCH_LIMIT = "pitch_limit"
    """A vehicle pitched to |theta| >= 80 deg, where J of eq. (3) is near-singular."""

    @property
    def interrupted(self) -> bool:
        """Stopped from outside (not a finished result)."""
        return self in (StopReason.STOP_REQUESTED, StopReason.CTRL_C)

    @property
    def diverged(self) -> bool:
        """Stopped because the state left the model's range (the result is kept)."""
        return self in (StopReason.NOT_FINITE, StopReason.PITCH_LIMIT)
