"""Navigation filter of each AUV: an extended Kalman filter on eqs. (1)-(4) (docs/navigation.md).

State (18 per vehicle, docs/decisions.md "Navigation"):

* ``x[0:5] = eta = [x, y, z, theta, psi]`` and ``x[5:10] = nu = [u, v, w, q, r]``;
* ``x[10:15] = d``: the compound disturbance tau_d of eq. (4) as the nominal model sees
  it, a random walk: the plant's M, C, D differ from M*, C*, D* and the current and
  eq. (65) push it, so ``M* nu_dot = tau + d - C*(nu) nu - D*(nu) nu - g*(eta)``;
* ``x[15:18]``: a clone of (x, y, z) taken when a delayed position fix is taken
  (stochastic cloning), so the fix updates the position it measured, exactly in the
  linear case.

Prediction at the plant step ``dt`` (forward Euler, the discrete model the filter is
exact for): ``eta+ = eta + dt J(eta) nu`` (eq. (3)), ``nu+ = nu + dt M*^-1 (tau + d - h*)``,
``d+ = d``, with F the exact Jacobian of that map and ``P+ = F P F' + Q``; Q is white
noise of the given densities times dt, plus, at every controller period, the variance
``(kappa * delta_tau)^2`` on d: the force response of the nominal model is uncertain by a
fraction ``kappa`` (the plant's 80 % model gives 0.25), so a change of the commanded tau
moves the disturbance by about that much (:class:`FilterSettings` for the derivation).

Every sensor measures components of x directly (H a row of the identity), so the update
is processed one scalar at a time, in the Joseph form
``P = (I - K H) P (I - K H)' + K R K'``; sequential scalar updates with a diagonal R equal
the batch update (tested against filterpy). Angle innovations are wrapped to (-pi, pi].
The whole period (predictions at every plant step, the updates at the sensor steps) runs
in one compiled call for the fleet.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from auvdmpc.navigation.sensors import SensorSchedule
from auvdmpc.vehicle.model import ScalarModel, hydrodynamic_force, scalar_model
from auvdmpc.vehicle.parameters import VehicleParameters

FloatArray = NDArray[np.float64]

#: Layout of the filter state.
N_NAV = 10
"""Components of [eta, nu] (what the filter reports)."""
DISTURBANCE = 10
"""First index of the disturbance state d."""
CLONE = 15
"""First index of the cloned position of a delayed fix."""
N_STATE = 18

#: Indices of theta and psi (angle components).
THETA = 3
PSI = 4


def _finite_nonneg(name: str, value: float) -> None:
    if not (math.isfinite(float(value)) and float(value) >= 0):
        raise ValueError(f"{name}: expected a finite value >= 0, got {value!r}")


def _finite_positive(name: str, value: float) -> None:
    if not (math.isfinite(float(value)) and float(value) > 0):
        raise ValueError(f"{name}: expected a finite value > 0, got {value!r}")


@dataclass(frozen=True)
class FilterSettings:
    """Process noise and prior of the navigation filter (docs/navigation.md "Filter").

    Densities are per square root of a second (the per-step variance is density^2 dt).
    The defaults follow from the models, not from a tuning (docs/decisions.md
    "Navigation consistency and speed"): with d in the state the kinematics (3) and the kinetics
    are exact, so the densities on eta and nu cover only the Euler step against the
    plant's RK4 (below 1e-4 m per second of travel); the disturbance's random walk is
    that of eq. (65) as the nominal model sees it, ``(1 + kappa) a sin(w t)``: its
    density ``(1 + kappa) a sqrt(w / 2)`` spreads, over one correlation time 1/w, as far
    as the sine's RMS (largest over X, Y, Z: 0.145 N/sqrt(s); over M, N: 0.048); kappa is
    the relative error of the nominal force response, 1/0.8 - 1 = 0.25 for the paper's
    plant at 80 % of the nominal M, C, D.
    """

    position_noise: float = 1e-4
    """m/sqrt(s): random walk of x, y, z beyond eq. (3) (the Euler step)."""
    attitude_noise: float = 1e-5
    """rad/sqrt(s) on theta, psi."""
    velocity_noise: float = 1e-4
    """(m/s)/sqrt(s) on u, v, w."""
    rate_noise: float = 1e-5
    """(rad/s)/sqrt(s) on q, r."""
    force_noise: float = 0.15
    """N/sqrt(s): random walk of the disturbance forces (X, Y, Z)."""
    moment_noise: float = 0.05
    """N m/sqrt(s) on the disturbance moments (M, N)."""
    force_model_uncertainty: float = 0.25
    """kappa: relative error of the nominal force response, per change of tau."""
    initial_position_std: float = 0.5
    initial_attitude_std: float = 0.01
    initial_velocity_std: float = 0.02
    initial_rate_std: float = 0.005
    initial_force_std: float = 20.0
    initial_moment_std: float = 5.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.startswith("initial_"):
                _finite_positive(f"navigation.filter.{f.name}", value)
            else:
                _finite_nonneg(f"navigation.filter.{f.name}", value)

    def process_variance(self, dt: float) -> FloatArray:
        """Diagonal of Q per plant step of ``dt`` seconds (length 18; 0 on the clone)."""
        dens = [self.position_noise] * 3 + [self.attitude_noise] * 2
        dens += [self.velocity_noise] * 3 + [self.rate_noise] * 2
        dens += [self.force_noise] * 3 + [self.moment_noise] * 2 + [0.0] * 3
        return np.square(np.asarray(dens)) * dt

    def initial_std(self) -> FloatArray:
        """Prior standard deviations of [eta, nu, d] (length 15)."""
        s = [self.initial_position_std] * 3 + [self.initial_attitude_std] * 2
        s += [self.initial_velocity_std] * 3 + [self.initial_rate_std] * 2
        s += [self.initial_force_std] * 3 + [self.initial_moment_std] * 2
        return np.asarray(s, dtype=float)


@njit(cache=True)
def wrap_angle(a: float) -> float:
    """a wrapped to (-pi, pi]."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


@njit(cache=True)
def continuous_jacobian(sm: ScalarModel, x: FloatArray, A: FloatArray) -> None:
    """d(x_dot)/dx of the filter model at x, rows 0..9, columns 0..14 (structural entries).

    Kinematics eq. (3) and kinetics ``nu_dot = M*^-1 (tau + d - C* nu - D* nu - g*)``
    (:func:`auvdmpc.vehicle.model.hydrodynamic_force`); other entries are left as they are (0).
    """
    th, ps = x[3], x[4]
    u, v, w, q, r = x[5], x[6], x[7], x[8], x[9]
    cth, sth, cps, sps = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
    a = -sth * u + cth * w
    A[0, 3], A[0, 4] = cps * a, -(sps * cth * u + cps * v + sps * sth * w)
    A[0, 5], A[0, 6], A[0, 7] = cps * cth, -sps, cps * sth
    A[1, 3], A[1, 4] = sps * a, cps * cth * u - sps * v + cps * sth * w
    A[1, 5], A[1, 6], A[1, 7] = sps * cth, cps, sps * sth
    A[2, 3], A[2, 5], A[2, 7] = -cth * u - sth * w, -sth, cth
    A[3, 8] = 1.0
    A[4, 3], A[4, 9] = r * sth / (cth * cth), 1.0 / cth
    mu = sm.munk
    m1 = sm.mass + mu * sm.added[0]
    m2 = sm.mass + mu * sm.added[1]
    m3 = sm.mass + mu * sm.added[2]
    k13 = mu * (sm.added[0] - sm.added[2])
    k21 = mu * (sm.added[1] - sm.added[0])
    dl, dq = sm.damping_linear, sm.damping_quadratic
    # dh/d(theta, u, v, w, q, r) of h = C* nu + D* nu + g* per row (model.coriolis_force)
    rows = (
        (sm.net_weight * cth, dl[0] + 2 * dq[0] * abs(u), -m2 * r, m3 * q, m3 * w, -m2 * v),
        (0.0, m1 * r, dl[1] + 2 * dq[1] * abs(v), 0.0, 0.0, m1 * u),
        (sm.net_weight * sth, -m1 * q, 0.0, dl[2] + 2 * dq[2] * abs(w), -m1 * u, 0.0),
        (sm.righting * cth, k13 * w, 0.0, k13 * u, dl[3] + 2 * dq[3] * abs(q), 0.0),
        (0.0, k21 * v, k21 * u, 0.0, 0.0, dl[4] + 2 * dq[4] * abs(r)),
    )
    for i in range(5):
        inv = 1.0 / sm.inertia[i]
        row = rows[i]
        A[5 + i, 3] = -row[0] * inv
        for c in range(5):
            A[5 + i, 5 + c] = -row[1 + c] * inv
        A[5 + i, DISTURBANCE + i] = inv


@njit(cache=True)
def _f_rows_times(A: FloatArray, dt: float, P: FloatArray, G: FloatArray) -> None:
    """G[:10] = rows 0..9 of F P, F = I + dt A (structure of :func:`continuous_jacobian`)."""
    n = N_STATE
    for i in range(3):
        a3, a4, a5, a6, a7 = dt * A[i, 3], dt * A[i, 4], dt * A[i, 5], dt * A[i, 6], dt * A[i, 7]
        for c in range(n):
            G[i, c] = P[i, c] + (
                a3 * P[3, c] + a4 * P[4, c] + a5 * P[5, c] + a6 * P[6, c] + a7 * P[7, c]
            )
    for c in range(n):
        G[3, c] = P[3, c] + dt * P[8, c]
    a3, a9 = dt * A[4, 3], dt * A[4, 9]
    for c in range(n):
        G[4, c] = P[4, c] + (a3 * P[3, c] + a9 * P[9, c])
    for i in range(5, N_NAV):
        b = DISTURBANCE + i - 5
        a3, a5, a6, a7 = dt * A[i, 3], dt * A[i, 5], dt * A[i, 6], dt * A[i, 7]
        a8, a9, ab = dt * A[i, 8], dt * A[i, 9], dt * A[i, b]
        for c in range(n):
            G[i, c] = P[i, c] + (
                a3 * P[3, c] + a5 * P[5, c] + a6 * P[6, c] + a7 * P[7, c]
                + a8 * P[8, c] + a9 * P[9, c] + ab * P[b, c]
            )  # fmt: skip


@njit(cache=True)
def _f_row_times(A: FloatArray, dt: float, i: int, src: FloatArray, r: int) -> float:
    """Row i of (F - I) times column r of src', i.e. dt * sum_k A[i, k] src[r, k] (i < 10).

    The columns k are the structural non-zeros of row i of :func:`continuous_jacobian`.
    """
    if i < 3:
        return dt * (
            A[i, 3] * src[r, 3] + A[i, 4] * src[r, 4] + A[i, 5] * src[r, 5]
            + A[i, 6] * src[r, 6] + A[i, 7] * src[r, 7]
        )  # fmt: skip
    if i == 3:
        return dt * src[r, 8]
    if i == 4:
        return dt * (A[4, 3] * src[r, 3] + A[4, 9] * src[r, 9])
    return dt * (
        A[i, 3] * src[r, 3] + A[i, 5] * src[r, 5] + A[i, 6] * src[r, 6] + A[i, 7] * src[r, 7]
        + A[i, 8] * src[r, 8] + A[i, 9] * src[r, 9]
        + A[i, DISTURBANCE + i - 5] * src[r, DISTURBANCE + i - 5]
    )  # fmt: skip


@njit(cache=True)
def predict_covariance(
    sm: ScalarModel,
    xs: FloatArray,
    P: FloatArray,
    h: float,
    qd: FloatArray,
    A: FloatArray,
    G: FloatArray,
) -> None:
    """``P = F P F' + Q`` with F = I + h A(xs), in place; A, G are workspaces.

    F = [[F1, F2], [0, I]] (rows 10.. of F are those of I): with G = the F1-rows of F P,
    F P F' has P'[:10, :10] = G F1', P'[:10, 10:] = G[:, 10:] and P'[10:, 10:] = P.
    """  # fmt: skip
    continuous_jacobian(sm, xs, A)
    n = N_STATE
    _f_rows_times(A, h, P, G)
    for r in range(N_NAV):
        for c in range(r, N_NAV):
            val = G[r, c] + _f_row_times(A, h, c, G, r)
            P[r, c] = val
            P[c, r] = val
        for c in range(N_NAV, n):
            P[r, c] = G[r, c]
            P[c, r] = G[r, c]
    for i in range(n):
        P[i, i] += qd[i]


@njit(cache=True)
def predict_mean(sm: ScalarModel, x: FloatArray, tau: FloatArray, dt: float) -> None:
    """One forward-Euler step of the mean in place (module docstring)."""
    th, ps = x[3], x[4]
    cth, sth, cps, sps = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
    u, v, w, q, r = x[5], x[6], x[7], x[8], x[9]
    h = hydrodynamic_force(sm, cth, sth, u, v, w, q, r)
    x[0] += dt * (cps * cth * u - sps * v + cps * sth * w)
    x[1] += dt * (sps * cth * u + cps * v + sps * sth * w)
    x[2] += dt * (-sth * u + cth * w)
    x[3] += dt * q
    x[4] += dt * r / cth
    for i in range(5):
        x[5 + i] += dt * (tau[i] + x[DISTURBANCE + i] - h[i]) / sm.inertia[i]


@njit(cache=True)
def predict(
    sm: ScalarModel,
    x: FloatArray,
    P: FloatArray,
    tau: FloatArray,
    dt: float,
    qd: FloatArray,
    A: FloatArray,
    G: FloatArray,
) -> None:
    """One forward-Euler EKF prediction of ``dt`` in place: covariance, then mean."""
    predict_covariance(sm, x, P, dt, qd, A, G)
    predict_mean(sm, x, tau, dt)


@njit(cache=True)
def update_scalar(
    x: FloatArray, P: FloatArray, j: int, z: float, var: float, angle: bool, work: FloatArray
) -> None:
    """Kalman update with z = x[j] + noise of variance ``var``, Joseph form, in place.

    With H = e_j', p = P[:, j], s = p_j + var and K = p / s, the Joseph form
    ``P' = (I - K H) P (I - K H)' + var K K'`` is ``P - K p' - p K' + s K K'``, computed on
    one triangle and mirrored (exactly symmetric); ``work`` is a (2, 18) workspace.
    """
    n = N_STATE
    innov = z - x[j]
    if angle:
        innov = wrap_angle(innov)
    s = P[j, j] + var
    pj = work[0]
    k = work[1]
    for a in range(n):
        pj[a] = P[j, a]
        k[a] = P[j, a] / s
    for a in range(n):
        x[a] += k[a] * innov
    for a in range(n):
        ka, pa, ska = k[a], pj[a], s * k[a]
        for b in range(a, n):
            P[a, b] = P[a, b] - ka * pj[b] - pa * k[b] + ska * k[b]
    for a in range(n):
        for b in range(a):
            P[a, b] = P[b, a]


@njit(cache=True)
def clone_position(x: FloatArray, P: FloatArray) -> None:
    """Copy (x, y, z) and its covariance into the clone slots (stochastic cloning)."""
    n = N_STATE
    for a in range(3):
        x[CLONE + a] = x[a]
    for a in range(3):
        for c in range(n):
            P[CLONE + a, c] = P[a, c]
    for a in range(3):
        for c in range(n):
            P[c, CLONE + a] = P[c, a]


@njit(cache=True)
def _truth(traj_eta: FloatArray, traj_nu: FloatArray, row: int, auv: int, comp: int) -> float:
    if comp < 5:
        return traj_eta[row, auv, comp]
    return traj_nu[row, auv, comp - 5]


class FilterWork(NamedTuple):
    """Workspaces of every vehicle's filter (no allocation inside the compiled loop)."""

    A: FloatArray
    """(N, 10, 15): the continuous Jacobian."""
    G: FloatArray
    """(N, 18, 18): rows of F P."""
    pj: FloatArray
    """(N, 2, 18): a covariance row and the gain of a scalar update."""
    xs: FloatArray
    """(N, 18): the state at the start of the covariance step."""


@njit(cache=True)
def _run_vehicle(
    sm: ScalarModel,
    i: int,
    x: FloatArray,
    P: FloatArray,
    tau: FloatArray,
    dt: float,
    every: int,
    qd: FloatArray,
    g0: int,
    traj_eta: FloatArray,
    traj_nu: FloatArray,
    sched: SensorSchedule,
    cursors: NDArray[np.int64],
    work: FilterWork,
    out_x: FloatArray,
    out_std: FloatArray,
) -> None:
    """Steps g0 + 1 .. g0 + n_sub of vehicle i: predict, fill samples, update, clone.

    The mean moves every plant step; the covariance every ``every`` steps (global step
    multiples), linearised at the state where its step began, with ``qd`` the process
    variance of such a step (:class:`NavigationFilter`).
    """
    n_sub = traj_eta.shape[0] - 1
    end = sched.auv_ptr[i + 1]
    xs = work.xs[i]
    for c in range(N_NAV):
        out_x[0, i, c] = x[c]
        out_std[0, i, c] = math.sqrt(P[c, c])
    for j in range(1, n_sub + 1):
        g = g0 + j
        if (g - 1) % every == 0:
            xs[:] = x
        predict_mean(sm, x, tau, dt)
        if g % every == 0:
            predict_covariance(sm, xs, P, every * dt, qd, work.A[i], work.G[i])
        clone = False
        while cursors[1] < end:  # samples taken now get their value
            e = sched.by_taken[cursors[1]]
            if sched.taken[e] != g:
                break
            comp = sched.component[e]
            sched.value[e] = _truth(traj_eta, traj_nu, j, i, comp) + sched.noise[e]
            if sched.angle[e]:
                sched.value[e] = wrap_angle(sched.value[e])
            clone = clone or sched.delayed[e]
            cursors[1] += 1
        while cursors[0] < end:  # samples arriving now update the state
            e = cursors[0]
            if sched.arrival[e] != g:
                break
            comp = sched.component[e]
            target = CLONE + comp if sched.delayed[e] else comp
            update_scalar(
                x, P, target, sched.value[e], sched.variance[e], sched.angle[e], work.pj[i]
            )
            cursors[0] += 1
        if clone:
            clone_position(x, P)
        for c in range(N_NAV):
            out_x[j, i, c] = x[c]
            out_std[j, i, c] = math.sqrt(P[c, c])


@njit(cache=True)
def _run_fleet(
    packed: FloatArray,
    x: FloatArray,
    P: FloatArray,
    tau: FloatArray,
    tau_prev: FloatArray,
    kappa: float,
    dt: float,
    every: int,
    qd: FloatArray,
    g0: int,
    traj_eta: FloatArray,
    traj_nu: FloatArray,
    sched: SensorSchedule,
    cursors: NDArray[np.int64],
    work: FilterWork,
    out_x: FloatArray,
    out_std: FloatArray,
    out_nees: FloatArray,
    out_pos_std: FloatArray,
) -> bool:
    """One controller period of every vehicle; False (nothing moved) for non-finite input.

    At the period's end also the NEES against the true state (``out_nees``) and
    ``sqrt(trace P_pos)`` (``out_pos_std``) of every vehicle, (N,) each.
    """
    n = x.shape[0]
    for i in range(n):
        for a in range(5):
            if not (np.isfinite(tau[i, a]) and np.isfinite(x[i, a])):
                return False
    for s in range(traj_eta.shape[0]):
        for i in range(n):
            for a in range(5):
                if not (np.isfinite(traj_eta[s, i, a]) and np.isfinite(traj_nu[s, i, a])):
                    return False
    for i in range(n):
        sm = scalar_model(packed[i if packed.shape[0] > 1 else 0])
        for a in range(5):
            jump = kappa * (tau[i, a] - tau_prev[i, a])
            P[i, DISTURBANCE + a, DISTURBANCE + a] += jump * jump
            tau_prev[i, a] = tau[i, a]
        _run_vehicle(
            sm, i, x[i], P[i], tau[i], dt, every, qd, g0, traj_eta, traj_nu, sched, cursors[i],
            work, out_x, out_std,
        )  # fmt: skip
        out_pos_std[i] = math.sqrt(P[i, 0, 0] + P[i, 1, 1] + P[i, 2, 2])
    fleet_nees(P, x, traj_eta[-1], traj_nu[-1], out_nees)
    return True


@njit(cache=True)
def fleet_nees(
    P: FloatArray, x: FloatArray, eta: FloatArray, nu: FloatArray, out: FloatArray
) -> None:
    """NEES ``e' P^-1 e`` of [eta, nu] per vehicle, e = estimate - truth (psi wrapped).

    A diagnostic for whoever knows the truth (the simulator): ``P`` (N, 18, 18), ``x``
    (N, 18), true ``eta``, ``nu`` (N, 5); solved by Cholesky of the 10 x 10 block.
    """
    L = np.zeros((N_NAV, N_NAV))
    e = np.zeros(N_NAV)
    for i in range(x.shape[0]):
        for a in range(5):
            e[a] = x[i, a] - eta[i, a]
            e[5 + a] = x[i, 5 + a] - nu[i, a]
        e[PSI] = wrap_angle(e[PSI])
        for r in range(N_NAV):  # Cholesky P = L L'
            for c in range(r + 1):
                s = P[i, r, c]
                for t in range(c):
                    s -= L[r, t] * L[c, t]
                L[r, c] = math.sqrt(s) if r == c else s / L[c, c]
        total = 0.0
        for r in range(N_NAV):  # forward substitution L y = e, NEES = y' y
            s = e[r]
            for t in range(r):
                s -= L[r, t] * e[t]
            e[r] = s / L[r, r]
            total += e[r] * e[r]
        out[i] = total


class NavigationFilter:
    """The EKF of every AUV of a fleet, advanced one controller period at a time.

    Parameters
    ----------
    nominal
        Nominal parameters M*, C*, D*, g* (one set shared, or one per vehicle).
    n_auv
        Number of vehicles.
    dt
        Plant step [s] (the prediction step of the mean).
    settings
        Process noise and prior.
    covariance_every
        Plant steps per covariance prediction (>= 1; 1: the exact EKF of the Euler model).
        The covariance is needed only where a sample is taken or arrives and at the ends
        of the controller periods: every such step must be a multiple of it
        (:func:`covariance_step` gives the largest), and in between the reported standard
        deviations are those of the last covariance step (docs/navigation.md "Filter").
    """

    def __init__(
        self,
        nominal: VehicleParameters | Sequence[VehicleParameters],
        n_auv: int,
        dt: float,
        settings: FilterSettings | None = None,
        covariance_every: int = 1,
    ) -> None:
        if n_auv < 1:
            raise ValueError(f"n_auv: expected >= 1, got {n_auv!r}")
        if int(covariance_every) != covariance_every or covariance_every < 1:
            raise ValueError(
                f"covariance_every: expected an integer >= 1, got {covariance_every!r}"
            )
        _finite_positive("dt", dt)
        sets = [nominal] if isinstance(nominal, VehicleParameters) else list(nominal)
        if len(sets) not in (1, n_auv):
            raise ValueError(f"nominal: expected 1 or {n_auv} parameter sets, got {len(sets)}")
        self.settings = settings if settings is not None else FilterSettings()
        self.n_auv = n_auv
        self.dt = float(dt)
        self._packed = np.ascontiguousarray(np.stack([p.packed() for p in sets]))
        self.covariance_every = int(covariance_every)
        self._qd = self.settings.process_variance(dt * self.covariance_every)
        self.x = np.zeros((n_auv, N_STATE))
        """Filter state per vehicle (module docstring for the layout)."""
        self.P = np.zeros((n_auv, N_STATE, N_STATE))
        """Covariance per vehicle."""
        self._tau_prev = np.zeros((n_auv, 5))
        self._cursors = np.zeros((n_auv, 2), dtype=np.int64)
        self.nees = np.full(n_auv, np.nan)
        """NEES of [eta, nu] against the truth at the end of the last period (nan before)."""
        self.position_std = np.zeros(n_auv)
        """sqrt(trace P_pos) per vehicle [m], kept current by :meth:`reset` and :meth:`run`."""
        self._work = FilterWork(
            A=np.zeros((n_auv, N_NAV, DISTURBANCE + 5)),
            G=np.zeros((n_auv, N_STATE, N_STATE)),
            pj=np.zeros((n_auv, 2, N_STATE)),
            xs=np.zeros((n_auv, N_STATE)),
        )

    def reset(self, eta: FloatArray, nu: FloatArray, sched: SensorSchedule) -> None:
        """Start from the prior mean (eta, nu), d = 0, the prior covariance, at step 0."""
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        shape = (self.n_auv, 5)
        if eta.shape != shape or nu.shape != shape or not np.isfinite(eta).all():
            raise ValueError(f"eta, nu: expected finite arrays of shape {shape}")
        if sched.auv_ptr.shape != (self.n_auv + 1,):
            raise ValueError(f"sched: expected a schedule for {self.n_auv} AUVs")
        self.x[:] = 0.0
        self.x[:, :5] = eta
        self.x[:, 5:10] = nu
        self.P[:] = 0.0
        var = np.square(self.settings.initial_std())
        for i in range(self.n_auv):
            self.P[i, : DISTURBANCE + 5, : DISTURBANCE + 5] = np.diag(var)
            clone_position(self.x[i], self.P[i])
        self._tau_prev[:] = 0.0
        self._cursors[:] = sched.auv_ptr[:-1, None]
        self.nees[:] = np.nan
        self.position_std[:] = np.sqrt(np.trace(self.P[:, :3, :3], axis1=1, axis2=2))

    def run(
        self,
        sched: SensorSchedule,
        g0: int,
        tau: FloatArray,
        traj_eta: FloatArray,
        traj_nu: FloatArray,
        out_x: FloatArray,
        out_std: FloatArray,
    ) -> None:
        """Advance every vehicle over plant steps g0+1 .. g0+n_sub with tau held.

        ``traj_eta``, ``traj_nu`` (n_sub + 1, N, 5): the true state at steps g0..g0+n_sub
        (what the sensors sample). Writes the estimate of [eta, nu] and its standard
        deviations at those steps into ``out_x``, ``out_std`` (n_sub + 1, N, 10); row 0 is
        the estimate the period starts from. Updates :attr:`nees` (against the truth at
        step g0 + n_sub) and :attr:`position_std`.

        Raises
        ------
        ValueError
            For a non-finite tau, state or trajectory (nothing is changed), or a period
            whose ends are not covariance steps.
        """
        m = self.covariance_every
        if g0 % m or (traj_eta.shape[0] - 1) % m:
            raise ValueError(
                f"g0, n_sub: expected multiples of covariance_every = {m}, got {g0}, "
                f"{traj_eta.shape[0] - 1}"
            )
        ok = _run_fleet(
            self._packed, self.x, self.P, np.ascontiguousarray(tau, dtype=np.float64),
            self._tau_prev, self.settings.force_model_uncertainty, self.dt,
            self.covariance_every, self._qd, int(g0), traj_eta, traj_nu, sched, self._cursors,
            self._work, out_x, out_std, self.nees, self.position_std,
        )  # fmt: skip
        if not ok:
            raise ValueError("tau, traj_eta, traj_nu: expected finite values")


def initial_estimate(
    eta: FloatArray, nu: FloatArray, settings: FilterSettings, rng: np.random.Generator
) -> tuple[FloatArray, FloatArray]:
    """A prior mean consistent with the prior: the truth plus a draw of its spread."""
    std = settings.initial_std()
    e = np.asarray(eta, dtype=float) + rng.standard_normal(np.shape(eta)) * std[:5]
    v = np.asarray(nu, dtype=float) + rng.standard_normal(np.shape(nu)) * std[5:10]
    return e, v


__all__ = [
    "CLONE",
    "DISTURBANCE",
    "N_NAV",
    "N_STATE",
    "FilterSettings",
    "FilterWork",
    "NavigationFilter",
    "clone_position",
    "continuous_jacobian",
    "fleet_nees",
    "initial_estimate",
    "predict",
    "predict_covariance",
    "predict_mean",
    "update_scalar",
    "wrap_angle",
]
