"""Compound-disturbance observers of one vehicle: FTESO (7), linear ESO (67), FTESO (68).

All three share :class:`DisturbanceObserver` (``reset``, ``update``, ``run``,
``tau_d_hat``, ``state``); :func:`make_observer` builds one by name, and
:class:`ObserverBank` runs a whole fleet's in one compiled call. Conventions (timing,
discretisation, the auxiliary variable of eqs. (5)-(6)) are in :mod:`auvdmpc.observers.base`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from numpy.typing import ArrayLike

from auvdmpc.observers.bank import ObserverBank
from auvdmpc.observers.base import (
    MAX_OBSERVER_STEP,
    DisturbanceObserver,
    ObserverGains,
    ObserverState,
    sig,
    sig_scalar,
)
from auvdmpc.observers.eso import LinearESO
from auvdmpc.observers.fteso import FTESO
from auvdmpc.observers.fteso68 import FTESO68
from auvdmpc.vehicle.parameters import VehicleParameters

#: Observer classes by the names used in scenario files (``observer.kind``).
OBSERVERS: dict[str, type[DisturbanceObserver]] = {
    FTESO.kind: FTESO,
    LinearESO.kind: LinearESO,
    FTESO68.kind: FTESO68,
}


def make_observer(
    kind: str,
    params: VehicleParameters,
    gains: ObserverGains | None = None,
    *,
    alpha1: float | None = None,
    beta1: ArrayLike | None = None,
    beta2: ArrayLike | None = None,
    beta3: ArrayLike | None = None,
) -> DisturbanceObserver:
    """Build an observer by name.

    Parameters
    ----------
    kind
        ``'fteso'`` (eq. (7)), ``'eso'`` (eq. (67)) or ``'fteso68'`` (eq. (68)).
    params
        The nominal vehicle parameters.
    gains
        Base gains (Table 1 when omitted).
    alpha1, beta1, beta2, beta3
        Override the corresponding field of ``gains`` (validated as :class:`ObserverGains`).

    Returns
    -------
    DisturbanceObserver
        A freshly reset observer of the requested kind.
    """
    try:
        cls = OBSERVERS[kind]
    except (KeyError, TypeError):
        raise ValueError(
            f"kind: unknown observer {kind!r}; expected one of {sorted(OBSERVERS)}"
        ) from None
    base = ObserverGains() if gains is None else gains
    # ObserverGains validates and converts the overrides (arrays to 5-tuples).
    candidates = (("alpha1", alpha1), ("beta1", beta1), ("beta2", beta2), ("beta3", beta3))
    overrides: dict[str, Any] = {name: value for name, value in candidates if value is not None}
    return cls(params, replace(base, **overrides) if overrides else base)


__all__ = [
    "FTESO",
    "FTESO68",
    "MAX_OBSERVER_STEP",
    "OBSERVERS",
    "DisturbanceObserver",
    "LinearESO",
    "ObserverBank",
    "ObserverGains",
    "ObserverState",
    "make_observer",
    "sig",
    "sig_scalar",
]
