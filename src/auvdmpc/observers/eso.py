"""The linear extended state observer of eq. (67) (the paper's comparison [43]).

Per DOF, with ``e1 = z1_hat - z1``:

* ``z1_hat' = z2_hat - beta1 a1 e1 + G + tau``
* ``z2_hat' = -beta1^2 a2 e1``

so the error dynamics have the characteristic polynomial ``s^2 + a1 beta1 s + a2 beta1^2``;
with ``a1 = 2``, ``a2 = 1`` (docs/decisions.md "Observers") both poles sit at ``-beta1``.
There is no third state: ``z3_hat`` stays 0. Forward Euler at the plant step; see
:mod:`auvdmpc.observers.base` for the timing convention.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numba import njit

from auvdmpc.observers.base import (
    ROW_INTEGRAL,
    ROW_W,
    ROW_Z2,
    BlockKernel,
    DisturbanceObserver,
    FloatArray,
    ObserverGains,
)
from auvdmpc.vehicle.model import scalar_model


@njit(cache=True)
def linear_eso_block(
    p: FloatArray,
    form: int,
    gains: FloatArray,
    exponents: FloatArray,
    state: FloatArray,
    nu_seq: FloatArray,
    forces: FloatArray,
    tau: FloatArray,
    dt: float,
    out: FloatArray,
) -> None:
    """Forward-Euler steps of eq. (67); ``gains`` rows ``(beta1 a1, beta1^2 a2, unused)``.

    Same state layout and conventions as :func:`auvdmpc.observers.fteso.fteso_block`;
    ``exponents`` is unused (the observer is linear) and kept for the common signature.
    """
    inertia = scalar_model(p).inertia
    for k in range(nu_seq.shape[0]):
        for i in range(5):
            nu_i = nu_seq[k, i]
            e1 = state[ROW_W, i] - inertia[i] * nu_i
            z2 = state[ROW_Z2, i]
            state[ROW_W, i] += dt * (z2 - gains[0, i] * e1 - forces[k, i] + tau[i])
            state[ROW_Z2, i] = z2 - dt * gains[1, i] * e1
            state[ROW_INTEGRAL, i] += dt * nu_i
            out[k, i] = state[ROW_Z2, i]


class LinearESO(DisturbanceObserver):
    """Linear ESO of eq. (67): bandwidth ``beta1`` (Table 1), ``a1 = 2``, ``a2 = 1``.

    Only ``beta1``, ``linear_a1`` and ``linear_a2`` of the gains are used.
    """

    kind: ClassVar[str] = "eso"
    _kernel: ClassVar[BlockKernel] = staticmethod(linear_eso_block)

    @staticmethod
    def _gain_rows(gains: ObserverGains) -> FloatArray:
        beta1 = np.asarray(gains.beta1)
        return np.array([gains.linear_a1 * beta1, gains.linear_a2 * beta1**2, np.zeros(5)])

    @staticmethod
    def _exponent_values(gains: ObserverGains) -> FloatArray:
        return np.zeros(3)
