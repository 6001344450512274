"""The true plant of every AUV: fixed-step RK4 with the exact compound disturbance of eq. (4).

True dynamics (per AUV, true parameters M, C, D, g; PAPER_NOTES.md "Vehicle"):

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
* tau_c is eq. (65) (:func:`auvdmpc.environment.paper_tau_c_into`), scaled by
  ``disturbance_gain`` and evaluated with the true nu at every RK stage.

The control tau is held over a call to :meth:`Plant.advance` (zero-order hold); the
current is interpolated linearly between the samples given on the step grid, so within
a step ``vdot_c^n`` is constant.

Compound disturbance (eq. (4)), logged exactly: with the nominal (starred) model the
controllers and observers know,
``tau_d = M* nu_dot + C*(nu) nu + D*(nu) nu + g*(eta) - tau``, where nu_dot is the true
acceleration. With a uniform scale s of M, C, D, no current and g = 0 it equals
``(1/s - 1) tau + tau_c / s`` (0.25 tau + 1.25 tau_c for s = 0.8, PAPER_NOTES.md
"Observers").
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvdmpc.environment import paper_tau_c_into
from auvdmpc.vehicle.model import acceleration
from auvdmpc.vehicle.parameters import PACK_INERTIA, VehicleParameters

FloatArray = NDArray[np.float64]
ParameterSets = VehicleParameters | Sequence[VehicleParameters]

_I0 = PACK_INERTIA.start


@njit(cache=True)
def _body_from_earth(theta: float, psi: float, vec: FloatArray, out: FloatArray) -> None:
    """out = R(theta, psi)^T vec, R the rotation block of J in eq. (3) (phi = 0)."""
    cth, sth = np.cos(theta), np.sin(theta)
    cps, sps = np.cos(psi), np.sin(psi)
    out[0] = cps * cth * vec[0] + sps * cth * vec[1] - sth * vec[2]
    out[1] = -sps * vec[0] + cps * vec[1]
    out[2] = cps * sth * vec[0] + sps * sth * vec[1] + cth * vec[2]


@njit(cache=True)
def _derivative(
    p: FloatArray,
    eta: FloatArray,
    nu: FloatArray,
    tau: FloatArray,
    t: float,
    gain: float,
    has_current: bool,
    vc: FloatArray,
    vc_dot: FloatArray,
    eta_dot: FloatArray,
    nu_dot: FloatArray,
    tau_c: FloatArray,
) -> None:
    """True (eta_dot, nu_dot) of one AUV (module docstring); tau_c is written too."""
    th, ps = eta[3], eta[4]
    cth, sth = np.cos(th), np.sin(th)
    cps, sps = np.cos(ps), np.sin(ps)
    u, v, w, q, r = nu[0], nu[1], nu[2], nu[3], nu[4]
    # eq. (1) with J of eq. (3)
    eta_dot[0] = cps * cth * u - sps * v + cps * sth * w
    eta_dot[1] = sps * cth * u + cps * v + sps * sth * w
    eta_dot[2] = -sth * u + cth * w
    eta_dot[3] = q
    eta_dot[4] = r / cth
    if gain != 0.0:
        paper_tau_c_into(t, nu, gain, tau_c)
    else:
        tau_c[:] = 0.0
    force = tau + tau_c
    if has_current:
        nu_c = np.empty(3)
        rate = np.empty(3)
        _body_from_earth(th, ps, vc, nu_c)
        _body_from_earth(th, ps, vc_dot, rate)
        nu_r = nu.copy()
        for a in range(3):
            nu_r[a] -= nu_c[a]
        acc = acceleration(p, eta, nu_r, force)
        # d/dt(nu_c) = R^T vdot_c - omega x nu_c with R's own rate omega = (-r tan(theta), q, r)
        p_rot = -r * sth / cth
        nu_dot[0] = acc[0] + rate[0] - (q * nu_c[2] - r * nu_c[1])
        nu_dot[1] = acc[1] + rate[1] - (r * nu_c[0] - p_rot * nu_c[2])
        nu_dot[2] = acc[2] + rate[2] - (p_rot * nu_c[1] - q * nu_c[0])
        nu_dot[3] = acc[3]
        nu_dot[4] = acc[4]
    else:
        acc = acceleration(p, eta, nu, force)
        for a in range(5):
            nu_dot[a] = acc[a]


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
) -> None:
    """RK4 over n_steps for every AUV; rows of p_* are per AUV, or one row shared."""
    n_auv = eta0.shape[0]
    eta = np.empty(5)
    nu = np.empty(5)
    eta_s = np.empty(5)
    nu_s = np.empty(5)
    ke = np.empty((4, 5))
    kn = np.empty((4, 5))
    tau_c = np.empty(5)
    tau_c_s = np.empty(5)
    zero5 = np.zeros(5)
    vc0 = np.zeros(3)
    vc1 = np.zeros(3)
    vcm = np.zeros(3)
    vc_dot = np.zeros(3)
    half = 0.5 * dt
    for i in range(n_auv):
        pt = p_true[i if p_true.shape[0] > 1 else 0]
        pn = p_nominal[i if p_nominal.shape[0] > 1 else 0]
        ti = tau[i]
        eta[:] = eta0[i]
        nu[:] = nu0[i]
        for k in range(n_steps):
            t = t0 + k * dt
            if has_current:
                for a in range(3):
                    vc0[a] = current[k, a]
                    vc1[a] = current[k + 1, a]
                    vcm[a] = 0.5 * (vc0[a] + vc1[a])
                    vc_dot[a] = (vc1[a] - vc0[a]) / dt
            _derivative(pt, eta, nu, ti, t, gain, has_current, vc0, vc_dot, ke[0], kn[0], tau_c)
            # eq. (4) at the start of the step: tau_d = M* (nu_dot - nu_dot*_free) - tau,
            # where M* nu_dot*_free = -C* nu - D* nu - g* (nominal, unforced).
            free = acceleration(pn, eta, nu, zero5)
            for a in range(5):
                out_tau_d[k, i, a] = pn[_I0 + a] * (kn[0, a] - free[a]) - ti[a]
                out_tau_c[k, i, a] = tau_c[a]
            for a in range(5):
                eta_s[a] = eta[a] + half * ke[0, a]
                nu_s[a] = nu[a] + half * kn[0, a]
            _derivative(
                pt, eta_s, nu_s, ti, t + half, gain, has_current, vcm, vc_dot, ke[1], kn[1], tau_c_s
            )
            for a in range(5):
                eta_s[a] = eta[a] + half * ke[1, a]
                nu_s[a] = nu[a] + half * kn[1, a]
            _derivative(
                pt, eta_s, nu_s, ti, t + half, gain, has_current, vcm, vc_dot, ke[2], kn[2], tau_c_s
            )
            for a in range(5):
                eta_s[a] = eta[a] + dt * ke[2, a]
                nu_s[a] = nu[a] + dt * kn[2, a]
            _derivative(
                pt, eta_s, nu_s, ti, t + dt, gain, has_current, vc1, vc_dot, ke[3], kn[3], tau_c_s
            )
            for a in range(5):
                eta[a] += dt / 6.0 * (ke[0, a] + 2.0 * ke[1, a] + 2.0 * ke[2, a] + ke[3, a])
                nu[a] += dt / 6.0 * (kn[0, a] + 2.0 * kn[1, a] + 2.0 * kn[2, a] + kn[3, a])
                out_eta[k, i, a] = eta[a]
                out_nu[k, i, a] = nu[a]


def _pack(name: str, params: ParameterSets) -> FloatArray:
    sets = [params] if isinstance(params, VehicleParameters) else list(params)
    if not sets or not all(isinstance(s, VehicleParameters) for s in sets):
        raise ValueError(
            f"{name}: expected a VehicleParameters or a non-empty list of them (one per AUV)"
        )
    return np.ascontiguousarray(np.stack([s.packed() for s in sets]))


def _fleet_array(name: str, value: ArrayLike, n_auv: int | None) -> FloatArray:
    arr = np.ascontiguousarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 5 or (n_auv is not None and arr.shape[0] != n_auv):
        want = "(N, 5)" if n_auv is None else f"({n_auv}, 5)"
        raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every value must be finite")
    return arr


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
        RK4 step [s], > 0 (default 0.01 s, PAPER_NOTES.md "Simulation").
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
        eta_arr = _fleet_array("eta", eta, self._n_auv)
        n_auv = eta_arr.shape[0]
        nu_arr = _fleet_array("nu", nu, n_auv)
        tau_arr = _fleet_array("tau", tau, n_auv)
        if isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) or n_steps < 1:
            raise ValueError(f"n_steps: expected an integer >= 1, got {n_steps!r}")
        start = float(t0)
        if not math.isfinite(start):
            raise ValueError(f"t0: expected a finite time, got {t0!r}")
        has_current, current_arr = self._current(current, int(n_steps))
        shape = (int(n_steps), n_auv, 5)
        for name, out in (
            ("out_eta", out_eta),
            ("out_nu", out_nu),
            ("out_tau_d", out_tau_d),
            ("out_tau_c", out_tau_c),
        ):
            if (
                not isinstance(out, np.ndarray)
                or out.shape != shape
                or out.dtype != np.float64
                or not out.flags.writeable
            ):
                got = out.shape if isinstance(out, np.ndarray) else type(out).__name__
                raise ValueError(f"{name}: expected a writeable float64 array {shape}, got {got}")
        _advance(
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

    @staticmethod
    def _current(current: ArrayLike | None, n_steps: int) -> tuple[bool, FloatArray]:
        if current is None:
            return False, np.zeros((n_steps + 1, 3))
        arr = np.ascontiguousarray(current, dtype=np.float64)
        if arr.shape != (n_steps + 1, 3):
            raise ValueError(f"current: expected shape ({n_steps + 1}, 3), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("current: every value must be finite")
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
        tau_c = np.empty(5)
        for i in range(n_auv):
            p = self._p_true[i if self._p_true.shape[0] > 1 else 0]
            _derivative(
                p,
                eta_arr[i],
                nu_arr[i],
                tau_arr[i],
                float(t),
                self._gain,
                has_current,
                vc,
                vc_dot,
                eta_dot[i],
                nu_dot[i],
                tau_c,
            )
        return eta_dot, nu_dot
