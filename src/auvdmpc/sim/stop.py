"""Why a closed-loop run ended, as a type (the logs' ``reason`` text says it for people).

Code asks a reason what it is (``stop.interrupted``, ``stop.diverged``) instead of matching
the text: the text is kept for result.nc's ``reason`` attribute and for messages, the
:class:`StopReason` for decisions (the CLI's exit status, what ``reproduce`` keeps). This
module imports nothing heavy, so the CLI can use it before a run starts.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from enum import StrEnum
from types import FrameType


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


@contextmanager
def interrupt_flag() -> Iterator[threading.Event]:
    """An event set by Ctrl-C (SIGINT), which still goes to the handler before it (Python's
    raises KeyboardInterrupt) as usual.

    Python drops a KeyboardInterrupt raised inside a callback (a weakref or ctypes one, such
    as numba's compiler uses while it compiles a kernel for the first time), so the event
    tells that Ctrl-C was pressed even then (docs/decisions.md "Ctrl-C"). Outside the main
    thread, or when SIGINT is ignored or left to the system (the sweep's workers), nothing
    is installed and the event is never set.
    """
    hit = threading.Event()
    previous = signal.getsignal(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread() or not callable(previous):
        yield hit
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        hit.set()
        previous(signum, frame)

    signal.signal(signal.SIGINT, handler)
    try:
        yield hit
    finally:
        signal.signal(signal.SIGINT, previous)
