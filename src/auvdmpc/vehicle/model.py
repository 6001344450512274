"""Model matrices of the 5-DOF AUV, eqs. (1)-(4) of Zhang et al. (2023).

``eta = [x, y, z, theta, psi]`` (NED earth frame), ``nu = [u, v, w, q, r]`` (body frame).
Every function is compiled with numba (cached) so the plant integrator, the observers and
the controllers share one implementation; they take the parameter vector of
:meth:`auvdmpc.vehicle.VehicleParameters.packed`.

Coriolis-centripetal matrix (PAPER_NOTES "Vehicle")
----------------------------------------------------
``C(nu) = C_RB(nu) + C_A(nu)`` following Fossen (Handbook, 2011/2021). With roll removed
(p = 0) and CG = CB = origin:

* ``C_RB`` in the *omega* form ``[[m S(omega), 0], [0, -S(I omega)]]``, whose rotational
  block vanishes in 5 DOF; or in Fossen's *m2c* form ``[[0, -m S(nu1)], [-m S(nu1),
  -S(I nu2)]]``. Both give the same vector ``C_RB(nu) nu``; they differ only when the
  matrix is frozen and multiplied by other velocities (inner-loop prediction).
* ``C_A`` with the Munk-moment entries removed (as in Fossen's remus100 model) is zero in
  5 DOF; with ``munk_moment`` it is Fossen's full ``[[0, -S(A11 nu1)], [-S(A11 nu1),
  -S(A22 nu2)]]`` restricted to (u, v, w, q, r).

Either way C is skew-symmetric, so ``nu' C(nu) nu = 0``.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from auvdmpc.vehicle.parameters import (
    PACK_ADDED,
    PACK_BG_Z,
    PACK_BUOYANCY,
    PACK_DLIN,
    PACK_DQUAD,
    PACK_INERTIA,
    PACK_MASS,
    PACK_MUNK,
    PACK_WEIGHT,
)

FloatArray = NDArray[np.float64]

#: Integer codes of the C_RB parametrisation, for the compiled kernels.
FORM_OMEGA = 0
FORM_M2C = 1

_I0 = PACK_INERTIA.start
_DL0 = PACK_DLIN.start
_DQ0 = PACK_DQUAD.start
_A0 = PACK_ADDED.start


@njit(cache=True)
def kinematics_matrix(eta: FloatArray) -> FloatArray:
    """J(eta) of eq. (3): body velocities to earth-frame rates (undefined at |theta| = pi/2)."""
    th = eta[3]
    ps = eta[4]
    cth = np.cos(th)
    sth = np.sin(th)
    cps = np.cos(ps)
    sps = np.sin(ps)
    J = np.zeros((5, 5))
    J[0, 0] = cps * cth
    J[0, 1] = -sps
    J[0, 2] = cps * sth
    J[1, 0] = sps * cth
    J[1, 1] = cps
    J[1, 2] = sps * sth
    J[2, 0] = -sth
    J[2, 2] = cth
    J[3, 3] = 1.0
    J[4, 4] = 1.0 / cth
    return J


@njit(cache=True)
def inertia_matrix(p: FloatArray) -> FloatArray:
    """M = M_RB + M_A (diagonal), eq. (2)."""
    M = np.zeros((5, 5))
    for i in range(5):
        M[i, i] = p[_I0 + i]
    return M


@njit(cache=True)
def coriolis_matrix(p: FloatArray, nu: FloatArray, form: int = FORM_OMEGA) -> FloatArray:
    """C(nu) = C_RB(nu) + C_A(nu) of eq. (2) in the chosen C_RB form (module docstring)."""
    m = p[PACK_MASS]
    u, v, w, q, r = nu[0], nu[1], nu[2], nu[3], nu[4]
    C = np.zeros((5, 5))
    if form == FORM_OMEGA:
        # m S(omega), omega = (0, q, r): rows (u, v, w), columns (u, v, w)
        C[0, 1] = -m * r
        C[0, 2] = m * q
        C[1, 0] = m * r
        C[2, 0] = -m * q
    else:
        # -m S(nu1) blocks, columns/rows (q, r) only (p = 0 removed)
        C[0, 3] = m * w
        C[0, 4] = -m * v
        C[1, 4] = m * u
        C[2, 3] = -m * u
        C[3, 0] = -m * w
        C[3, 2] = m * u
        C[4, 0] = m * v
        C[4, 1] = -m * u
    if p[PACK_MUNK] != 0.0:
        a1 = p[_A0 + 0] * u
        a2 = p[_A0 + 1] * v
        a3 = p[_A0 + 2] * w
        # -S(a) in (translation, rotation) and (rotation, translation) blocks
        C[0, 3] += a3
        C[0, 4] += -a2
        C[1, 4] += a1
        C[2, 3] += -a1
        C[3, 0] += -a3
        C[3, 2] += a1
        C[4, 0] += a2
        C[4, 1] += -a1
        # -S(A22 nu2) restricted to (q, r) vanishes because p = 0.
    return C


@njit(cache=True)
def damping_matrix(p: FloatArray, nu: FloatArray) -> FloatArray:
    """D(nu) = D_lin + D_quad |nu| (diagonal), PAPER_NOTES "Vehicle"."""
    D = np.zeros((5, 5))
    for i in range(5):
        D[i, i] = p[_DL0 + i] + p[_DQ0 + i] * abs(nu[i])
    return D


@njit(cache=True)
def restoring_forces(p: FloatArray, eta: FloatArray) -> FloatArray:
    """g(eta) with phi = 0, CB at the origin and CG ``bg_z`` below it (Fossen, eq. 4.15)."""
    W = p[PACK_WEIGHT]
    B = p[PACK_BUOYANCY]
    zg = p[PACK_BG_Z]
    th = eta[3]
    g = np.zeros(5)
    g[0] = (W - B) * np.sin(th)
    g[2] = -(W - B) * np.cos(th)
    g[3] = zg * W * np.sin(th)
    return g


@njit(cache=True)
def coriolis_force(
    p: FloatArray, u: float, v: float, w: float, q: float, r: float
) -> tuple[float, float, float, float, float]:
    """The vector C(nu) nu of eq. (2) as five scalars (allocation-free, for compiled loops).

    The product is the same in both C_RB forms (module docstring), so no form is needed.
    """
    m = p[PACK_MASS]
    c0 = m * (q * w - r * v)
    c1 = m * r * u
    c2 = -m * q * u
    c3 = 0.0
    c4 = 0.0
    if p[PACK_MUNK] != 0.0:
        a1 = p[_A0 + 0] * u
        a2 = p[_A0 + 1] * v
        a3 = p[_A0 + 2] * w
        c0 += a3 * q - a2 * r
        c1 += a1 * r
        c2 += -a1 * q
        c3 += -a3 * u + a1 * w
        c4 += a2 * u - a1 * v
    return c0, c1, c2, c3, c4


@njit(cache=True)
def acceleration_into(
    p: FloatArray, cth: float, sth: float, nu: FloatArray, force: FloatArray, out: FloatArray
) -> None:
    """nu_dot of eq. (2) written into ``out`` (5,), with ``cos(theta)``, ``sin(theta)`` given.

    Allocation-free core of :func:`acceleration` for the plant's RK4 loop, which has the
    trigonometric values of theta already (eq. (3)); g(eta) is that of
    :func:`restoring_forces`.
    """
    c0, c1, c2, c3, c4 = coriolis_force(p, nu[0], nu[1], nu[2], nu[3], nu[4])
    W = p[PACK_WEIGHT]
    net = W - p[PACK_BUOYANCY]
    g0 = net * sth
    g2 = -net * cth
    g3 = p[PACK_BG_Z] * W * sth
    out[0] = (force[0] - c0 - (p[_DL0] + p[_DQ0] * abs(nu[0])) * nu[0] - g0) / p[_I0]
    out[1] = (force[1] - c1 - (p[_DL0 + 1] + p[_DQ0 + 1] * abs(nu[1])) * nu[1]) / p[_I0 + 1]
    out[2] = (force[2] - c2 - (p[_DL0 + 2] + p[_DQ0 + 2] * abs(nu[2])) * nu[2] - g2) / p[_I0 + 2]
    out[3] = (force[3] - c3 - (p[_DL0 + 3] + p[_DQ0 + 3] * abs(nu[3])) * nu[3] - g3) / p[_I0 + 3]
    out[4] = (force[4] - c4 - (p[_DL0 + 4] + p[_DQ0 + 4] * abs(nu[4])) * nu[4]) / p[_I0 + 4]


@njit(cache=True)
def acceleration(p: FloatArray, eta: FloatArray, nu: FloatArray, force: FloatArray) -> FloatArray:
    """nu_dot solving eq. (2): M nu_dot = force - C(nu) nu - D(nu) nu - g(eta).

    ``force`` is the sum of the control input and any external force (tau + tau_c).
    """
    out = np.empty(5)
    acceleration_into(p, np.cos(eta[3]), np.sin(eta[3]), nu, force, out)
    return out
