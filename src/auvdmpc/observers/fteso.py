"""The third-order fast finite-time ESO of eq. (7) (the paper's proposed observer).

With ``e1 = z1_hat - z1`` (per DOF, gains diagonal):

* ``z1_hat' = z2_hat - beta1 (sig^a1(e1) + e1) + G + tau``
* ``z2_hat' = z3_hat - beta2 (sig^a2(e1) + 2 sig^a1(e1) + e1)``
* ``z3_hat' = -beta3 (sig^a3(e1) + 2 sig^a2(e1) + sig^a1(e1))``

with ``a2 = 2 a1 - 1``, ``a3 = 3 a1 - 2``, ``a1`` in (2/3, 1) (Table 1: 0.75), giving the
error dynamics (8). Discretised with forward Euler at the plant step; see
:mod:`auvdmpc.observers.base` for the timing convention and the integral of ``nu``.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numba import njit

from auvdmpc.observers.base import (
    ROW_INTEGRAL,
    ROW_W,
    ROW_Z2,
    ROW_Z3,
    BlockKernel,
    DisturbanceObserver,
    FloatArray,
    ObserverGains,
    sig_powers,
)
from auvdmpc.vehicle.model import scalar_model


@njit(cache=True)
def fteso_block(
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
    """Forward-Euler steps of eq. (7); ``gains`` rows beta1..3, ``exponents`` alpha1..3.

    ``state`` rows (w_hat = z1_hat - integral(nu), z2_hat, z3_hat, integral(nu)) are
    advanced in place; ``out[k]`` receives z2_hat after step ``k``. ``forces[k]`` is the
    nominal ``C* nu + D* nu + g*`` at step ``k``
    (:func:`auvdmpc.observers.base.nominal_force_seq`, which has also checked every input
    finite). Scalar code (no allocation, no reference counting per step); for Table 1's
    alpha_1 = 0.75 the powers come from square roots
    (:func:`auvdmpc.observers.base.sig_powers`).
    """
    inertia = scalar_model(p).inertia
    a1 = exponents[0]
    a2 = exponents[1]
    a3 = exponents[2]
    quarter = a1 == 0.75 and a2 == 0.5 and a3 == 0.25
    for k in range(nu_seq.shape[0]):
        for i in range(5):
            nu_i = nu_seq[k, i]
            e1 = state[ROW_W, i] - inertia[i] * nu_i
            s1, s2, s3 = sig_powers(e1, a1, a2, a3, quarter)
            z2 = state[ROW_Z2, i]
            z3 = state[ROW_Z3, i]
            state[ROW_W, i] += dt * (z2 - gains[0, i] * (s1 + e1) - forces[k, i] + tau[i])
            state[ROW_Z2, i] = z2 + dt * (z3 - gains[1, i] * (s2 + 2.0 * s1 + e1))
            state[ROW_Z3, i] = z3 - dt * gains[2, i] * (s3 + 2.0 * s2 + s1)
            state[ROW_INTEGRAL, i] += dt * nu_i
            out[k, i] = state[ROW_Z2, i]


class FTESO(DisturbanceObserver):
    """Third-order fast finite-time ESO, eq. (7), with gains ``alpha1``, ``beta1..3``.

    Initial state (docs/decisions.md "Observers"): ``z1_hat = z1(0)``, ``z2_hat = z3_hat = 0``.
    """

    kind: ClassVar[str] = "fteso"
    _kernel: ClassVar[BlockKernel] = staticmethod(fteso_block)

    @staticmethod
    def _gain_rows(gains: ObserverGains) -> FloatArray:
        return np.array([gains.beta1, gains.beta2, gains.beta3])

    @staticmethod
    def _exponent_values(gains: ObserverGains) -> FloatArray:
        return np.array([gains.alpha1, gains.alpha2, gains.alpha3])
