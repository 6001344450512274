"""The second-order finite-time ESO of eq. (68) (the paper's comparison [18]).

Per DOF, with ``e1 = z1_hat - z1``:

* ``z1_hat' = z2_hat - beta1 sig^(3/4)(e1) + G + tau``
* ``z2_hat' = -beta2 sig^(1/2)(e1)``

with ``beta1``, ``beta2`` of Table 1 (docs/decisions.md "Observers"). There is no third state:
``z3_hat`` stays 0. Forward Euler at the plant step; see :mod:`auvdmpc.observers.base`.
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
    sig_powers,
)
from auvdmpc.vehicle.model import scalar_model

#: The fixed powers of eq. (68).
FTESO68_EXPONENTS = (0.75, 0.5)


@njit(cache=True)
def fteso68_block(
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
    """Forward-Euler steps of eq. (68); ``gains`` rows (beta1, beta2, unused).

    ``exponents[:2]`` are the powers (3/4, 1/2). Same state layout and conventions as
    :func:`auvdmpc.observers.fteso.fteso_block`.
    """
    inertia = scalar_model(p).inertia
    p1 = exponents[0]
    p2 = exponents[1]
    # (3/4, 1/2) are the first two of the square-root triple of sig_powers
    quarter = p1 == 0.75 and p2 == 0.5
    for k in range(nu_seq.shape[0]):
        for i in range(5):
            nu_i = nu_seq[k, i]
            e1 = state[ROW_W, i] - inertia[i] * nu_i
            s1, s2, _ = sig_powers(e1, p1, p2, 0.25, quarter)
            z2 = state[ROW_Z2, i]
            state[ROW_W, i] += dt * (z2 - gains[0, i] * s1 - forces[k, i] + tau[i])
            state[ROW_Z2, i] = z2 - dt * gains[1, i] * s2
            state[ROW_INTEGRAL, i] += dt * nu_i
            out[k, i] = state[ROW_Z2, i]


class FTESO68(DisturbanceObserver):
    """Finite-time ESO of eq. (68) with ``beta1``, ``beta2`` of Table 1, powers 3/4 and 1/2.

    Only ``beta1`` and ``beta2`` of the gains are used.
    """

    kind: ClassVar[str] = "fteso68"
    _kernel: ClassVar[BlockKernel] = staticmethod(fteso68_block)

    @staticmethod
    def _gain_rows(gains: ObserverGains) -> FloatArray:
        return np.array([gains.beta1, gains.beta2, np.zeros(5)])

    @staticmethod
    def _exponent_values(gains: ObserverGains) -> FloatArray:
        return np.array([FTESO68_EXPONENTS[0], FTESO68_EXPONENTS[1], 0.0])
