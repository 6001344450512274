"""The three control schemes of the paper's Section 4, as a type with properties.

Code asks a scheme what it is (``scheme.dual_loop``, ``scheme.uses_observer``,
``scheme.laguerre``) instead of comparing letters. ``Scheme`` is a ``StrEnum``, so
``Scheme("a") == "a"`` and a scenario's ``scheme: a`` converts without a table.
"""

from __future__ import annotations

from enum import StrEnum


class Scheme(StrEnum):
    """(a) FTESO + dual-loop DMPC + Laguerre, (b) FTESO + dual-loop DMPC with standard
    increments, (c) standard single-loop DMPC without a disturbance estimate (Section 4)."""

    A = "a"
    B = "b"
    C = "c"

    @property
    def dual_loop(self) -> bool:
        """Outer kinematic loop (18)-(33) feeding an inner dynamic loop (34)-(42)."""
        return self is not Scheme.C

    @property
    def uses_observer(self) -> bool:
        """Whether the inner loop feeds the observer's tau_d_hat forward (eq. 36)."""
        return self is not Scheme.C

    @property
    def laguerre(self) -> bool:
        """Whether the input increments are Laguerre-parameterised (eqs. 43-53)."""
        return self is Scheme.A

    @classmethod
    def parse(cls, value: object) -> Scheme:
        """``value`` as a scheme, or a ValueError naming it and the allowed letters."""
        try:
            return cls(str(value))
        except ValueError:
            allowed = ", ".join(repr(s.value) for s in cls)
            raise ValueError(
                f"scheme: {value!r} is not a scheme; expected one of {allowed}"
            ) from None
