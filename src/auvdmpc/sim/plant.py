"""The true plant of every AUV: fixed-step RK4 with the exact compound disturbance of eq. (4).

True dynamics (per AUV, true parameters M, C, D, g; docs/decisions.md "Vehicle"):

* kinematics, eq. (1) and (3): ``eta_dot = J(eta) nu``;
* kinetics with an irrotational ocean current ``v_c^n`` (earth frame) entering through the
  relative velocity ``nu_r = nu - nu_c``, ``nu_c = [R(theta, psi)^T v_c^n; 0; 0]``
  (R is the upper 3 x 3 block of J in eq. (3)), following Fossen (2021, *Handbook of
  Marine Craft Hydrodynamics and Motion Control*, 2nd ed., Ch. 10, ocean currents):
  ``M nu_r_dot = tau + tau_c - C(nu_r) nu_r - D(nu_r) nu_r - g(eta)`` and
  ``nu_dot = nu_r_dot + d/dt(nu_c)`` with
  ``d/dt(R^T v_c^n) = R^T vdot_c^n - S(omega_R) R^T v_c^n``. Here omega_R is the angular
  velocity at which ``R(theta, psi)`` really turns under eq. (3):
  ``omega_R = (-r tan(theta), q, r)``. Fossen's irrotational-current result uses the body
  rate ``(p, q, r)``; with roll removed p = 0, but keeping phi = 0 while yawing at a pitch
  needs ``p = -psi_dot sin(theta)``, so ``(0, q, r)`` would be inconsistent with eq. (3)
  and push a vehicle at rest in a uniform current through the water (about 2e-3 m/s of
  heave after 3 s at theta = 0.1 rad, r = 0.2 rad/s). Both agree at theta = 0.
  Without current this is eq. (2).
* tau_c is eq. (65) (the constants of :mod:`auvdmpc.environment`), scaled by
  ``disturbance_gain`` and evaluated with the true nu at every RK stage; its time part
  ``sin(omega t)`` is the same for every vehicle and is evaluated once per stage time for
  the whole fleet.

The control tau is held over a call to :meth:`Plant.advance` (zero-order hold); the
current is interpolated linearly between the samples given on the step grid, so within
a step ``vdot_c^n`` is constant.

Compound disturbance (eq. (4)), logged exactly: with the nominal (starred) model the
controllers and observers know,
``tau_d = M* nu_dot + C*(nu) nu + D*(nu) nu + g*(eta) - tau``, where nu_dot is the true
acceleration. With a uniform scale s of M, C, D, no current and g = 0 it equals
``(1/s - 1) tau + tau_c / s`` (0.25 tau + 1.25 tau_c for s = 0.8, docs/decisions.md
"Observers").
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvdmpc.environment import SIGN_AMPLITUDE, SINE_AMPLITUDE, SINE_FREQUENCY
from auvdmpc.vehicle.model import ScalarModel, hydrodynamic_force, scalar_model
from auvdmpc.vehicle.parameters import PACK_INERTIA, VehicleParameters

FloatArray = NDArray[np.float64]
ParameterSets = VehicleParameters | Sequence[VehicleParameters]

_I0 = PACK_INERTIA.start


Vec3 = tuple[float, float, float]
Vec5 = tuple[float, float, float, float, float]


@njit(cache=True)
def _body_from_earth(cth: float, sth: float, cps: float, sps: float, vec: Vec3) -> Vec3:
    """R(theta, psi)^T vec, R the rotation block of J in eq. (3) (phi = 0)."""
    return (
        cps * cth * vec[0] + sps * cth * vec[1] - sth * vec[2],
        -sps * vec[0] + cps * vec[1],
        cps * sth * vec[0] + sps * sth * vec[1] + cth * vec[2],
    )


@njit(cache=True)
def _sign(x: float) -> float:
    """sign(x) with sign(0) = 0 (the paper's notation section)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(cache=True)
def _turned(angle: float, c: float, s: float, d: float) -> tuple[float, float]:
    """cos and sin of ``angle + d`` from ``c = cos(angle)``, ``s = sin(angle)``.

    The RK4 stages move theta and psi by a few 1e-4 rad: for |d| < 1e-3 the angle-sum
    formula with Taylor series of cos d and sin d (remainders below 1e-24, far under one
    ulp) replaces two library calls per angle and stage; larger steps call cos and sin.
    """
    if abs(d) >= 1e-3:
        return np.cos(angle + d), np.sin(angle + d)
    d2 = d * d
    cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)))
    sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0)))
    return c * cd - s * sd, s * cd + c * sd


@njit(cache=True)
def _rates(
    sm: ScalarModel,
    cth: float,
    sth: float,
    cps: float,
    sps: float,
    nu: Vec5,
    tau: Vec5,
    sine: Vec5,
    gain: float,
    has_current: bool,
    vc: Vec3,
    vc_dot: Vec3,
) -> tuple[Vec5, Vec5, Vec5]:
    """True (eta_dot, nu_dot, tau_c) of one AUV at one RK4 stage (module docstring).

    Scalars and tuples only, so the RK4 loop makes no allocation and no reference-count
    update. ``sine`` is the time part of eq. (65) at this instant,
    ``SINE_AMPLITUDE * sin(SINE_FREQUENCY t)`` (shared by the fleet, see :func:`_advance`);
    ``cth, sth, cps, sps`` are cos and sin of theta and psi.
    """
    u, v, w, q, r = nu
    # eq. (1) with J of eq. (3)
    eta_dot = (
        cps * cth * u - sps * v + cps * sth * w,
        sps * cth * u + cps * v + sps * sth * w,
        -sth * u + cth * w,
        q,
        r / cth,
    )
    # eq. (65): sign part plus the shared time part
    tau_c = (
        gain * (SIGN_AMPLITUDE[0] * _sign(u) + sine[0]),
        gain * (SIGN_AMPLITUDE[1] * _sign(v) + sine[1]),
        gain * (SIGN_AMPLITUDE[2] * _sign(w) + sine[2]),
        gain * (SIGN_AMPLITUDE[3] * _sign(q) + sine[3]),
        gain * (SIGN_AMPLITUDE[4] * _sign(r) + sine[4]),
    )
    if has_current:
        nu_c = _body_from_earth(cth, sth, cps, sps, vc)
        rate = _body_from_earth(cth, sth, cps, sps, vc_dot)
        h = hydrodynamic_force(sm, cth, sth, u - nu_c[0], v - nu_c[1], w - nu_c[2], q, r)
        # d/dt(nu_c) = R^T vdot_c - omega x nu_c with R's own rate omega = (-r tan(theta), q, r)
        p_rot = -r * sth / cth
        extra = (
            rate[0] - (q * nu_c[2] - r * nu_c[1]),
            rate[1] - (r * nu_c[0] - p_rot * nu_c[2]),
            rate[2] - (p_rot * nu_c[1] - q * nu_c[0]),
            0.0,
            0.0,
        )
    else:
        h = hydrodynamic_force(sm, cth, sth, u, v, w, q, r)
        extra = (0.0, 0.0, 0.0, 0.0, 0.0)
    m = sm.inertia
    nu_dot = (
        (tau[0] + tau_c[0] - h[0]) / m[0] + extra[0],
        (tau[1] + tau_c[1] - h[1]) / m[1] + extra[1],
        (tau[2] + tau_c[2] - h[2]) / m[2] + extra[2],
        (tau[3] + tau_c[3] - h[3]) / m[3],
        (tau[4] + tau_c[4] - h[4]) / m[4],
    )
    return eta_dot, nu_dot, tau_c


@njit(cache=True)
def _row5(arr: FloatArray, j: int) -> Vec5:
    return (arr[j, 0], arr[j, 1], arr[j, 2], arr[j, 3], arr[j, 4])


@njit(cache=True)
def _inputs_finite(
    eta0: FloatArray,
    nu0: FloatArray,
    tau: FloatArray,
    n_steps: int,
    has_current: bool,
    current: FloatArray,
) -> bool:
    """Whether eta0, nu0, tau and (if used) the current samples 0..n_steps are finite."""
    for i in range(eta0.shape[0]):
        for a in range(5):
            if not (np.isfinite(eta0[i, a]) and np.isfinite(nu0[i, a]) and np.isfinite(tau[i, a])):
                return False
    if has_current:
        for k in range(n_steps + 1):
            for a in range(3):
                if not np.isfinite(current[k, a]):
                    return False
    return True


@njit(cache=True)
def _sine_table(gain: float, t0: float, half: float, n_steps: int) -> FloatArray:
    """Time part of eq. (65) at t0 + j dt / 2, j = 0..2 n_steps: every RK4 stage time of
    every AUV (the fleet shares it; only the sign part depends on the vehicle)."""
    sine = np.zeros((2 * n_steps + 1, 5))
    if gain != 0.0:
        for j in range(2 * n_steps + 1):
            t = t0 + j * half
            for a in range(5):
                sine[j, a] = SINE_AMPLITUDE[a] * np.sin(SINE_FREQUENCY[a] * t)
    return sine


@njit(cache=True)
def _current_over_step(current: FloatArray, k: int, dt: float) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """The current at the start, end and middle of plant step k, and its rate over it."""
    vc0 = (current[k, 0], current[k, 1], current[k, 2])
    vc1 = (current[k + 1, 0], current[k + 1, 1], current[k + 1, 2])
    vcm = (0.5 * (vc0[0] + vc1[0]), 0.5 * (vc0[1] + vc1[1]), 0.5 * (vc0[2] + vc1[2]))
    vc_dot = ((vc1[0] - vc0[0]) / dt, (vc1[1] - vc0[1]) / dt, (vc1[2] - vc0[2]) / dt)
    return vc0, vc1, vcm, vc_dot


@njit(cache=True)
def _store5(
    out: FloatArray, k: int, i: int, a0: float, a1: float, a2: float, a3: float, a4: float
) -> None:
    out[k, i, 0] = a0
    out[k, i, 1] = a1
    out[k, i, 2] = a2
    out[k, i, 3] = a3
    out[k, i, 4] = a4


@njit(cache=True)
def _advance(
    p_true: FloatArray,
    p_nominal: FloatArray,
    gain: float,
    dt: float,
    eta0: FloatArray,
    nu0: FloatArray,
    tau: FloatArray,
    t0: float,
    n_steps: int,
    has_current: bool,
    current: FloatArray,
    out_eta: FloatArray,
    out_nu: FloatArray,
    out_tau_d: FloatArray,
    out_tau_c: FloatArray,
) -> bool:
    """RK4 over n_steps for every AUV; rows of p_* are per AUV, or one row shared.

    Returns False, before integrating anything, when eta0, nu0, tau or the current hold a
    non-finite value (the caller names the argument). The RK4 loop itself works on
    scalars and tuples: no allocation, no reference counting.
    """
    if not _inputs_finite(eta0, nu0, tau, n_steps, has_current, current):
        return False
    n_auv = eta0.shape[0]
    half = 0.5 * dt
    sixth = dt / 6.0
    sine = _sine_table(gain, t0, half, n_steps)
    zero3 = (0.0, 0.0, 0.0)
    for i in range(n_auv):
        st = scalar_model(p_true[i if p_true.shape[0] > 1 else 0])
        sn = scalar_model(p_nominal[i if p_nominal.shape[0] > 1 else 0])
        ti = _row5(tau, i)
        x, y, z, th, ps = _row5(eta0, i)
        u, v, w, q, r = _row5(nu0, i)
        vc0 = vc1 = vcm = vc_dot = zero3
        for k in range(n_steps):
            if has_current:
                vc0, vc1, vcm, vc_dot = _current_over_step(current, k, dt)
            nu = (u, v, w, q, r)
            cth, sth, cps, sps = np.cos(th), np.sin(th), np.cos(ps), np.sin(ps)
            e1, n1, tc = _rates(
                st, cth, sth, cps, sps, nu, ti, _row5(sine, 2 * k), gain, has_current, vc0,
                vc_dot,
            )  # fmt: skip
            # eq. (4) at the start of the step: tau_d = M* (nu_dot - nu_dot*_free) - tau,
            # where M* nu_dot*_free = -C* nu - D* nu - g* (nominal, unforced).
            hn = hydrodynamic_force(sn, cth, sth, u, v, w, q, r)
            for a in range(5):
                out_tau_d[k, i, a] = sn.inertia[a] * n1[a] + hn[a] - ti[a]
                out_tau_c[k, i, a] = tc[a]
            mid = _row5(sine, 2 * k + 1)
            c2, s2 = _turned(th, cth, sth, half * e1[3])
            c2p, s2p = _turned(ps, cps, sps, half * e1[4])
            e2, n2, _ = _rates(
                st, c2, s2, c2p, s2p,
                (u + half * n1[0], v + half * n1[1], w + half * n1[2], q + half * n1[3],
                 r + half * n1[4]),
                ti, mid, gain, has_current, vcm, vc_dot,
            )  # fmt: skip
            c3, s3 = _turned(th, cth, sth, half * e2[3])
            c3p, s3p = _turned(ps, cps, sps, half * e2[4])
            e3, n3, _ = _rates(
                st, c3, s3, c3p, s3p,
                (u + half * n2[0], v + half * n2[1], w + half * n2[2], q + half * n2[3],
                 r + half * n2[4]),
                ti, mid, gain, has_current, vcm, vc_dot,
            )  # fmt: skip
            c4, s4 = _turned(th, cth, sth, dt * e3[3])
            c4p, s4p = _turned(ps, cps, sps, dt * e3[4])
            e4, n4, _ = _rates(
                st, c4, s4, c4p, s4p,
                (u + dt * n3[0], v + dt * n3[1], w + dt * n3[2], q + dt * n3[3], r + dt * n3[4]),
                ti, _row5(sine, 2 * k + 2), gain, has_current, vc1, vc_dot,
            )  # fmt: skip
            x += sixth * (e1[0] + 2.0 * e2[0] + 2.0 * e3[0] + e4[0])
            y += sixth * (e1[1] + 2.0 * e2[1] + 2.0 * e3[1] + e4[1])
            z += sixth * (e1[2] + 2.0 * e2[2] + 2.0 * e3[2] + e4[2])
            th += sixth * (e1[3] + 2.0 * e2[3] + 2.0 * e3[3] + e4[3])
            ps += sixth * (e1[4] + 2.0 * e2[4] + 2.0 * e3[4] + e4[4])
            u += sixth * (n1[0] + 2.0 * n2[0] + 2.0 * n3[0] + n4[0])
            v += sixth * (n1[1] + 2.0 * n2[1] + 2.0 * n3[1] + n4[1])
            w += sixth * (n1[2] + 2.0 * n2[2] + 2.0 * n3[2] + n4[2])
            q += sixth * (n1[3] + 2.0 * n2[3] + 2.0 * n3[3] + n4[3])
            r += sixth * (n1[4] + 2.0 * n2[4] + 2.0 * n3[4] + n4[4])
            _store5(out_eta, k, i, x, y, z, th, ps)
            _store5(out_nu, k, i, u, v, w, q, r)
    return True


def _tuple5(row: FloatArray) -> Vec5:
    return (float(row[0]), float(row[1]), float(row[2]), float(row[3]), float(row[4]))


def _pack(name: str, params: ParameterSets) -> FloatArray:
    sets = [params] if isinstance(params, VehicleParameters) else list(params)
    if not sets or not all(isinstance(s, VehicleParameters) for s in sets):
        raise ValueError(
            f"{name}: expected a VehicleParameters or a non-empty list of them (one per AUV)"
        )
    return np.ascontiguousarray(np.stack([s.packed() for s in sets]))


def _fleet_array(
    name: str, value: ArrayLike, n_auv: int | None, check_finite: bool = True
) -> FloatArray:
    """``value`` as a C-contiguous (N, 5) float array; finiteness is checked unless told not
    to (:meth:`Plant.advance` lets its compiled kernel check it, see :func:`_advance`)."""
    arr = np.ascontiguousarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 5 or (n_auv is not None and arr.shape[0] != n_auv):
        want = "(N, 5)" if n_auv is None else f"({n_auv}, 5)"
        raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    if check_finite and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every value must be finite")
    return arr


def _check_output(name: str, out: object, shape: tuple[int, int, int]) -> None:
    """ValueError unless ``out`` is a writeable float64 array of ``shape``."""
    if (
        not isinstance(out, np.ndarray)
        or out.shape != shape
        or out.dtype != np.float64
        or not out.flags.writeable
    ):
        got = out.shape if isinstance(out, np.ndarray) else type(out).__name__
        raise ValueError(f"{name}: expected a writeable float64 array {shape}, got {got}")


class Plant:
    """The true plant of a fleet of N AUVs (module docstring for the equations).

    Parameters
    ----------
    true_params : VehicleParameters or sequence of VehicleParameters
        Parameters of the simulated vehicles: one set for every AUV, or one per AUV (for
        per-AUV random uncertainty). The paper's choice, 80 % of the nominal M, C, D
        (Section 4), is made by the caller (``nominal.scaled(0.8, 0.8, 0.8)``).
    nominal_params : VehicleParameters or sequence of VehicleParameters
        The model the controllers know (the starred matrices of eq. (4)); used only to
        log the exact compound disturbance tau_d.
    disturbance_gain : float
        Factor on the external disturbance tau_c of eq. (65); 0 switches it off.
    dt : float
        RK4 step [s], > 0 (default 0.01 s, docs/decisions.md "Simulation").
    """

    def __init__(
        self,
        true_params: ParameterSets,
        nominal_params: ParameterSets,
        disturbance_gain: float = 1.0,
        dt: float = 0.01,
    ) -> None:
        self._p_true = _pack("true_params", true_params)
        self._p_nominal = _pack("nominal_params", nominal_params)
        counts = {c for c in (self._p_true.shape[0], self._p_nominal.shape[0]) if c > 1}
        if len(counts) > 1:
            raise ValueError(
                f"true_params, nominal_params: per-AUV lists must have the same length, got "
                f"{self._p_true.shape[0]} and {self._p_nominal.shape[0]}"
            )
        self._n_auv: int | None = counts.pop() if counts else None
        gain = float(disturbance_gain)
        if not math.isfinite(gain) or gain < 0:
            raise ValueError(
                f"disturbance_gain: expected a finite value >= 0, got {disturbance_gain!r}"
            )
        step = float(dt)
        if not math.isfinite(step) or step <= 0:
            raise ValueError(f"dt: expected a finite value > 0, got {dt!r}")
        self._gain = gain
        self._dt = step

    @property
    def dt(self) -> float:
        """RK4 step [s]."""
        return self._dt

    @property
    def disturbance_gain(self) -> float:
        """Factor on eq. (65)."""
        return self._gain

    @property
    def n_auv(self) -> int | None:
        """Fleet size fixed by per-AUV parameter lists, or None when one set is shared."""
        return self._n_auv

    def advance(
        self,
        eta: ArrayLike,
        nu: ArrayLike,
        tau: ArrayLike,
        t0: float,
        n_steps: int,
        current: ArrayLike | None,
        out_eta: FloatArray,
        out_nu: FloatArray,
        out_tau_d: FloatArray,
        out_tau_c: FloatArray,
    ) -> None:
        """Integrate every AUV over ``n_steps`` RK4 steps with tau held (one compiled call).

        Parameters
        ----------
        eta, nu : array_like, shape (N, 5)
            State at ``t0``; not modified.
        tau : array_like, shape (N, 5)
            Control force and moment [N, N m], held over the call (zero-order hold).
        t0 : float
            Time of the initial state [s]; step k runs over ``[t0 + k dt, t0 + (k+1) dt]``.
        n_steps : int
            Number of steps, >= 1.
        current : array_like, shape (n_steps + 1, 3), or None
            Earth-frame current at ``t0 + k dt``, k = 0..n_steps (linearly interpolated in
            between), or None for no current.
        out_eta, out_nu : ndarray, shape (n_steps, N, 5)
            Filled with the state AFTER each step (row k is the state at ``t0 + (k+1) dt``).
        out_tau_d : ndarray, shape (n_steps, N, 5)
            Filled with the exact compound disturbance of eq. (4) at the START of each step
            (row k at ``t0 + k dt``).
        out_tau_c : ndarray, shape (n_steps, N, 5)
            Filled with tau_c of eq. (65) at the start of each step.
        """
        eta_arr = _fleet_array("eta", eta, self._n_auv, check_finite=False)
        n_auv = eta_arr.shape[0]
        nu_arr = _fleet_array("nu", nu, n_auv, check_finite=False)
        tau_arr = _fleet_array("tau", tau, n_auv, check_finite=False)
        if isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) or n_steps < 1:
            raise ValueError(f"n_steps: expected an integer >= 1, got {n_steps!r}")
        start = float(t0)
        if not math.isfinite(start):
            raise ValueError(f"t0: expected a finite time, got {t0!r}")
        has_current, current_arr = self._current(current, int(n_steps))
        shape = (int(n_steps), n_auv, 5)
        _check_output("out_eta", out_eta, shape)
        _check_output("out_nu", out_nu, shape)
        _check_output("out_tau_d", out_tau_d, shape)
        _check_output("out_tau_c", out_tau_c, shape)
        finite = _advance(
            self._p_true,
            self._p_nominal,
            self._gain,
            self._dt,
            eta_arr,
            nu_arr,
            tau_arr,
            start,
            int(n_steps),
            has_current,
            current_arr,
            out_eta,
            out_nu,
            out_tau_d,
            out_tau_c,
        )
        if not finite:
            for name, arr in (("eta", eta_arr), ("nu", nu_arr), ("tau", tau_arr)):
                _fleet_array(name, arr, n_auv)
            raise ValueError("current: every value must be finite")

    @staticmethod
    def _current(current: ArrayLike | None, n_steps: int) -> tuple[bool, FloatArray]:
        if current is None:
            return False, np.zeros((n_steps + 1, 3))
        arr = np.ascontiguousarray(current, dtype=np.float64)
        if arr.shape != (n_steps + 1, 3):
            raise ValueError(f"current: expected shape ({n_steps + 1}, 3), got {arr.shape}")
        return True, arr

    def derivative(
        self,
        eta: ArrayLike,
        nu: ArrayLike,
        tau: ArrayLike,
        t: float,
        current: ArrayLike | None = None,
        current_rate: ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """The true state derivative of every AUV (what :meth:`advance` integrates).

        Parameters
        ----------
        eta, nu, tau : array_like, shape (N, 5)
            State and control.
        t : float
            Time [s] (enters eq. (65)).
        current, current_rate : array_like, shape (3,), optional
            Earth-frame current v_c^n [m/s] and its time derivative [m/s^2]; None is zero.

        Returns
        -------
        eta_dot, nu_dot : ndarray, shape (N, 5)
        """
        eta_arr = _fleet_array("eta", eta, self._n_auv)
        n_auv = eta_arr.shape[0]
        nu_arr = _fleet_array("nu", nu, n_auv)
        tau_arr = _fleet_array("tau", tau, n_auv)
        has_current = current is not None or current_rate is not None
        vc = np.zeros(3) if current is None else np.asarray(current, dtype=np.float64)
        vc_dot = np.zeros(3) if current_rate is None else np.asarray(current_rate, dtype=float)
        for name, vec in (("current", vc), ("current_rate", vc_dot)):
            if vec.shape != (3,) or not np.all(np.isfinite(vec)):
                raise ValueError(f"{name}: expected 3 finite values, got {vec.tolist()}")
        eta_dot = np.empty((n_auv, 5))
        nu_dot = np.empty((n_auv, 5))
        sine = SINE_AMPLITUDE * np.sin(SINE_FREQUENCY * float(t))
        sine5 = (float(sine[0]), float(sine[1]), float(sine[2]), float(sine[3]), float(sine[4]))
        vc3 = (float(vc[0]), float(vc[1]), float(vc[2]))
        vc_dot3 = (float(vc_dot[0]), float(vc_dot[1]), float(vc_dot[2]))
        for i in range(n_auv):
            sm = scalar_model(self._p_true[i if self._p_true.shape[0] > 1 else 0])
            theta, psi = float(eta_arr[i, 3]), float(eta_arr[i, 4])
            e_dot, n_dot, _ = _rates(
                sm,
                math.cos(theta),
                math.sin(theta),
                math.cos(psi),
                math.sin(psi),
                _tuple5(nu_arr[i]),
                _tuple5(tau_arr[i]),
                sine5,
                self._gain,
                has_current,
                vc3,
                vc_dot3,
            )
            eta_dot[i] = e_dot
            nu_dot[i] = n_dot
        return eta_dot, nu_dot
