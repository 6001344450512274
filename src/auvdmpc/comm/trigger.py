"""Event-triggered broadcasting: send a plan only when the receivers' copy has drifted.

The receivers of a vehicle hold the plan of its last frame, decoded, and shift it by its
age like any received plan (:meth:`auvdmpc.agent.Agent` via
:func:`auvdmpc.network.shift_plan`: held while at most one period old, then continued
with ``extrapolation``). :class:`EventTrigger` keeps exactly that copy (the sender decodes
its own frame) and, at every opportunity to send, compares it with the plan the vehicle
has now, over the whole horizon:

    send  <=>  never sent, or  age >= max_silence,  or
               max_l || p(k+l|k) - p_hat(k+l) || > threshold   (positions, m)

so between two frames the receivers know the sender's newest plan to within
``threshold`` plus the codec's bound (docs/communication.md "Event trigger"). A threshold
of 0 sends at every opportunity (the periodic broadcast).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from auvdmpc.network import Extrapolation

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TriggerSettings:
    """When a vehicle sends (docs/communication.md "Event trigger")."""

    threshold: float = 0.0
    """m: largest drift of the receivers' copy of the positions before a frame is sent."""
    max_silence: int = 20
    """Periods after which a frame is sent anyway (a heartbeat)."""
    extrapolation: Extrapolation = "linear"
    """How receivers continue a plan older than one period (``AgentConfig``'s)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.threshold) and self.threshold >= 0):
            raise ValueError(f"threshold: expected a finite value >= 0 (m), got {self.threshold!r}")
        if self.max_silence < 1:
            raise ValueError(f"max_silence: expected an integer >= 1, got {self.max_silence}")
        if self.extrapolation not in ("hold", "linear"):
            raise ValueError(
                f"extrapolation: expected 'hold' or 'linear', got {self.extrapolation!r}"
            )

    @property
    def periodic(self) -> bool:
        """Whether every opportunity is used (threshold 0)."""
        return self.threshold == 0.0


@njit(cache=True)
def _drift(copy: FloatArray, age: int, linear: bool, plan: FloatArray) -> float:
    """max_l || p(k+l|k) - p_hat(k+l) ||: ``copy`` shifted by ``age`` (held past its end, or
    continued by its last increment when ``linear``) against ``plan``, positions only
    (:func:`auvdmpc.network.shift_plan`'s rule, without its copy)."""
    n = copy.shape[0]
    last = n - 1
    worst = 0.0
    for m in range(n):
        src = m + age
        past = src - last if src > last else 0
        s = min(src, last)
        d2 = 0.0
        for c in range(3):
            p = copy[s, c]
            if linear and past > 0 and n > 1:
                p += past * (copy[last, c] - copy[last - 1, c])
            d2 += (p - plan[m, c]) ** 2
        worst = max(worst, math.sqrt(d2))
    return worst


class EventTrigger:
    """The send decision of one vehicle (see the module text)."""

    def __init__(self, settings: TriggerSettings) -> None:
        self.settings = settings
        self._copy: FloatArray | None = None
        self._stamp = 0
        self.last_drift = math.nan
        """Drift (m) found by the last :meth:`should_send` (NaN before a frame was sent)."""

    def should_send(self, k: int, y_plan: FloatArray) -> bool:
        """Whether the plan of period k (``y_plan``, (Np, >= 3)) must be sent now."""
        s = self.settings
        if s.periodic or self._copy is None:
            self.last_drift = math.nan
            return True
        if k - self._stamp >= s.max_silence:
            return True
        age = max(k - self._stamp, 0)
        linear = age > 1 and s.extrapolation == "linear"
        self.last_drift = _drift(self._copy, age, linear, np.asarray(y_plan, dtype=np.float64))
        return self.last_drift > s.threshold

    @property
    def reference(self) -> tuple[int, FloatArray] | None:
        """The stamp and decoded plan of the last frame sent (None before the first)."""
        return None if self._copy is None else (self._stamp, self._copy)

    def sent(self, stamp: int, decoded_plan: FloatArray) -> None:
        """Record the frame just sent: its stamp and the plan its receivers decode."""
        self._copy = np.array(decoded_plan, dtype=np.float64)
        self._stamp = stamp


__all__ = ["EventTrigger", "TriggerSettings"]
