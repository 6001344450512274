"""Model matrices of the 5-DOF AUV, eqs. (1)-(4) of Zhang et al. (2023).

``eta = [x, y, z, theta, psi]`` (NED earth frame), ``nu = [u, v, w, q, r]`` (body frame).
Every function is compiled with numba (cached) so the plant integrator, the observers and
the controllers share one implementation; they take the parameter vector of
:meth:`auvdmpc.vehicle.VehicleParameters.packed`.

Coriolis-centripetal matrix (docs/decisions.md "Vehicle")
---------------------------------------------------------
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

from typing import NamedTuple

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
    VehicleParameters,
)

FloatArray = NDArray[np.float64]

#: Integer codes of the C_RB parametrisation, for the compiled kernels.
FORM_OMEGA = 0
FORM_M2C = 1


def coriolis_form_code(params: VehicleParameters) -> int:
    """:data:`FORM_OMEGA` or :data:`FORM_M2C` for ``params.coriolis_form``."""
    return FORM_OMEGA if params.coriolis_form == "omega" else FORM_M2C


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
    """D(nu) = D_lin + D_quad |nu| (diagonal), docs/decisions.md "Vehicle"."""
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


Vec5 = tuple[float, float, float, float, float]


class ScalarModel(NamedTuple):
    """The scalars of a packed parameter vector, for allocation-free compiled loops.

    Passing an array to a compiled helper costs two atomic reference-count updates per
    call; a tuple is passed by value. Build it once per vehicle with :func:`scalar_model`.
    """

    mass: float
    """Rigid-body mass m [kg] (translational Coriolis terms)."""
    munk: float
    """1.0 when the Munk-moment added-mass terms are kept, else 0.0."""
    added: tuple[float, float, float]
    """Translational added masses (-X_udot, -Y_vdot, -Z_wdot) [kg]."""
    net_weight: float
    """W - B [N]."""
    righting: float
    """bg_z W [N m] (metacentric restoring moment per unit sin(theta))."""
    inertia: Vec5
    """Diagonal of M = M_RB + M_A."""
    damping_linear: Vec5
    """Diagonal of D_lin."""
    damping_quadratic: Vec5
    """Diagonal of D_quad."""


@njit(cache=True)
def scalar_model(p: FloatArray) -> ScalarModel:
    """The :class:`ScalarModel` of ``p = VehicleParameters.packed()``."""
    W = p[PACK_WEIGHT]
    return ScalarModel(
        p[PACK_MASS],
        p[PACK_MUNK],
        (p[_A0], p[_A0 + 1], p[_A0 + 2]),
        W - p[PACK_BUOYANCY],
        p[PACK_BG_Z] * W,
        (p[_I0], p[_I0 + 1], p[_I0 + 2], p[_I0 + 3], p[_I0 + 4]),
        (p[_DL0], p[_DL0 + 1], p[_DL0 + 2], p[_DL0 + 3], p[_DL0 + 4]),
        (p[_DQ0], p[_DQ0 + 1], p[_DQ0 + 2], p[_DQ0 + 3], p[_DQ0 + 4]),
    )


@njit(cache=True)
def coriolis_force(sm: ScalarModel, u: float, v: float, w: float, q: float, r: float) -> Vec5:
    """The vector C(nu) nu of eq. (2) as five scalars (the same in both C_RB forms)."""
    m = sm.mass
    c0 = m * (q * w - r * v)
    c1 = m * r * u
    c2 = -m * q * u
    c3 = 0.0
    c4 = 0.0
    if sm.munk != 0.0:
        a1 = sm.added[0] * u
        a2 = sm.added[1] * v
        a3 = sm.added[2] * w
        c0 += a3 * q - a2 * r
        c1 += a1 * r
        c2 += -a1 * q
        c3 += -a3 * u + a1 * w
        c4 += a2 * u - a1 * v
    return c0, c1, c2, c3, c4


@njit(cache=True)
def hydrodynamic_force(
    sm: ScalarModel, cth: float, sth: float, u: float, v: float, w: float, q: float, r: float
) -> Vec5:
    """``C(nu) nu + D(nu) nu + g(eta)`` of eq. (2) as five scalars, ``cth, sth`` = cos, sin theta.

    g(eta) is that of :func:`restoring_forces`; D(nu) that of :func:`damping_matrix`.
    """
    c0, c1, c2, c3, c4 = coriolis_force(sm, u, v, w, q, r)
    dl = sm.damping_linear
    dq = sm.damping_quadratic
    return (
        c0 + (dl[0] + dq[0] * abs(u)) * u + sm.net_weight * sth,
        c1 + (dl[1] + dq[1] * abs(v)) * v,
        c2 + (dl[2] + dq[2] * abs(w)) * w - sm.net_weight * cth,
        c3 + (dl[3] + dq[3] * abs(q)) * q + sm.righting * sth,
        c4 + (dl[4] + dq[4] * abs(r)) * r,
    )


@njit(cache=True)
def acceleration(p: FloatArray, eta: FloatArray, nu: FloatArray, force: FloatArray) -> FloatArray:
    """nu_dot solving eq. (2): M nu_dot = force - C(nu) nu - D(nu) nu - g(eta).

    ``force`` is the sum of the control input and any external force (tau + tau_c).
    """
    sm = scalar_model(p)
    h = hydrodynamic_force(sm, np.cos(eta[3]), np.sin(eta[3]), nu[0], nu[1], nu[2], nu[3], nu[4])
    out = np.empty(5)
    for i in range(5):
        out[i] = (force[i] - h[i]) / sm.inertia[i]
    return out
