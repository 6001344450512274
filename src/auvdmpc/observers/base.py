"""Shared machinery of the disturbance observers of eqs. (5)-(8), (67) and (68).

Every observer of this package estimates the compound disturbance ``tau_d`` of eq. (4) of
one 5-DOF vehicle from its body velocity ``nu`` (and pose ``eta`` for the restoring term),
the applied force ``tau`` and the *nominal* model ``M*, C*, D*, g*``.

Auxiliary variable (eqs. (5)-(6))
---------------------------------
``z1 = M* nu + integral(nu)`` so that ``z1_dot = G + tau + tau_d`` with
``G = nu - C*(nu) nu - D*(nu) nu - g*(eta)``. The extended states are ``z2 = tau_d`` and
``z3 = z2_dot``; ``e_k = z_hat_k - z_k`` (docs/decisions.md "Observers").

Discretisation and timing convention
------------------------------------
The observers run at the plant step (docs/decisions.md "Observers": 100 Hz by default) with
forward Euler. One step ``update(eta_k, nu_k, tau_k, dt)`` uses the measurement taken at
``t_k`` and the force applied over ``[t_k, t_k + dt)``; afterwards ``tau_d_hat`` is the
estimate for ``t_{k+1} = t_k + dt`` (it has not yet seen the measurement at ``t_{k+1}``).
``run(nu_seq, tau, dt)`` is ``len(nu_seq)`` such steps with ``nu_seq[j]`` measured at
``t_0 + j dt``; row ``j`` of its result is the estimate for ``t_0 + (j + 1) dt``.
Steps above :data:`MAX_OBSERVER_STEP` are rejected (docs/decisions.md "Observers"): with gains
up to 160 the discrete finite-time terms leave a limit cycle that grows steeply with the
step (measured on the torpedo with a constant disturbance: about 0.01 N per DOF at
0.01 s, 0.1 N at 0.02 s, 6 N at 0.05 s and thousands of N at 0.1 s).

Why the integral of nu cancels exactly
--------------------------------------
``G`` contains ``+nu`` only because ``z1`` contains ``integral(nu)``. The observer integrates
that integral itself, with the same forward-Euler rule as ``z1_hat``: both receive
``dt * nu_k`` at step ``k``, so in ``e1 = z1_hat - M* nu - integral(nu)`` the two cancel
exactly in discrete time, as they do in continuous time. The compiled kernels therefore
propagate ``w_hat = z1_hat - integral(nu)`` (no ``nu`` term, ``e1 = w_hat - M* nu``), which
is the same arithmetic without adding and subtracting a growing, position-sized integral
(whose round-off would otherwise reach ``e1`` and, through ``sig^(alpha3)``, ``z3_hat``);
the integral is kept, with the same rule, only to report ``z1_hat``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np
from numba import njit, vectorize
from numpy.typing import ArrayLike, NDArray

from auvdmpc.vehicle.model import (
    ScalarModel,
    coriolis_form_code,
    hydrodynamic_force,
    scalar_model,
)
from auvdmpc.vehicle.parameters import Vec5, VehicleParameters

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]

#: Largest accepted observer step [s] (docs/decisions.md "Observers").
MAX_OBSERVER_STEP = 0.02

#: Rows of the internal state array: ``w_hat = z1_hat - integral(nu)``, ``z2_hat``,
#: ``z3_hat`` and the observer's own integral of ``nu``.
ROW_W, ROW_Z2, ROW_Z3, ROW_INTEGRAL = 0, 1, 2, 3


@njit(cache=True)
def sig_scalar(x: float, p: float) -> float:
    """``sig^p(x) = sign(x) |x|^p`` for one value, exactly 0 at ``x = 0`` for every ``p``.

    Notation of Section 2.1 of the paper (``sign(0) = 0``, so ``sig^0 = sign``). NaN
    propagates.
    """
    if x > 0.0:
        return x**p
    if x < 0.0:
        return -((-x) ** p)
    if x == 0.0:
        return 0.0
    return x


@vectorize(["float64(float64, float64)"], cache=True)
def sig(x: float, p: float) -> float:
    """Element-wise ``sig^p(x) = sign(x) |x|^p`` (a NumPy ufunc, callable from numba).

    Exactly 0 at ``x = 0`` for every ``p`` (also ``p = 0`` and ``p < 0``), odd in ``x``,
    broadcasts ``x`` and ``p`` like any ufunc.
    """
    return sig_scalar(x, p)


@njit(cache=True)
def sig_powers(x: float, a1: float, a2: float, a3: float, quarter: bool) -> Vec3:
    """``(sig^a1(x), sig^a2(x), sig^a3(x))`` as :func:`sig_scalar` defines them.

    With ``quarter`` (the caller's promise that ``(a1, a2, a3) = (3/4, 1/2, 1/4)``, Table 1's
    alpha_1 = 0.75 in eq. (7)) the powers come from two square roots,
    ``|x|^(1/4) = sqrt(sqrt|x|)``, ``|x|^(3/4) = |x|^(1/2) |x|^(1/4)``, about 7 times
    cheaper than three ``pow`` calls and within 2 ulp of them.
    """
    if not quarter:
        return sig_scalar(x, a1), sig_scalar(x, a2), sig_scalar(x, a3)
    # Branch-free: the sign of an estimation error is noise, and a branch on it mispredicts
    # half the time (the observers ran 1.2 times slower). sign(x) * sqrt|x| is the
    # two-branch form bit for bit: 0 at +-0, NaN for NaN (sign 0 times sqrt(NaN)).
    sign = (1.0 if x > 0.0 else 0.0) - (1.0 if x < 0.0 else 0.0)
    half = np.sqrt(abs(x))
    fourth = np.sqrt(half)
    return sign * (half * fourth), sign * half, sign * fourth


@njit(cache=True)
def finite_block(nu_seq: FloatArray, eta_seq: FloatArray, tau: FloatArray) -> bool:
    """Whether every value of a block's inputs is finite (checked before any state changes)."""
    for k in range(nu_seq.shape[0]):
        for i in range(5):
            if not np.isfinite(nu_seq[k, i]):
                return False
    for k in range(eta_seq.shape[0]):
        for i in range(5):
            if not np.isfinite(eta_seq[k, i]):
                return False
    for i in range(5):
        if not np.isfinite(tau[i]):
            return False
    return True


@njit(cache=True)
def nominal_force_at(
    sm: ScalarModel,
    needs_pose: bool,
    theta: float,
    u: float,
    v: float,
    w: float,
    q: float,
    r: float,
) -> Vec5:
    """``C*(nu) nu + D*(nu) nu + g*(eta)`` (``nu - G`` of eq. (5)) from scalars.

    ``theta`` is used only when g* does not vanish (``needs_pose``). Scalars only: the
    block kernels call this every step, and an array argument would cost two atomic
    reference-count updates per call.
    """
    cth, sth = 1.0, 0.0
    if needs_pose:
        cth, sth = np.cos(theta), np.sin(theta)
    return hydrodynamic_force(sm, cth, sth, u, v, w, q, r)


@njit(cache=True)
def nominal_force_seq(
    p: FloatArray, nu_seq: FloatArray, eta_seq: FloatArray, tau: FloatArray, out: FloatArray
) -> bool:
    """``out[k] = C*(nu_k) nu_k + D*(nu_k) nu_k + g*(eta_k)`` (``nu - G`` of eq. (5)).

    The nominal force every observer of one vehicle needs at each step; the block
    kernels take it as input so that a vehicle's observers share one evaluation. Returns
    False, before writing anything, when ``nu_seq``, ``eta_seq`` or ``tau`` holds a
    non-finite value (:func:`finite_block`): the inputs of a block are checked here, once.
    ``eta_seq`` has one row per step, or a single row used for every step (only read when
    g* does not vanish).
    """
    if not finite_block(nu_seq, eta_seq, tau):
        return False
    sm = scalar_model(p)
    needs_pose = sm.net_weight != 0.0 or sm.righting != 0.0
    pose_row = eta_seq.shape[0] > 1
    for k in range(nu_seq.shape[0]):
        h = nominal_force_at(
            sm, needs_pose, eta_seq[k if pose_row else 0, 3],
            nu_seq[k, 0], nu_seq[k, 1], nu_seq[k, 2], nu_seq[k, 3], nu_seq[k, 4],
        )  # fmt: skip
        for i in range(5):
            out[k, i] = h[i]
    return True


def _gain_vector(name: str, value: ArrayLike) -> Vec5:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (5,):
        raise ValueError(
            f"{name}: expected 5 per-DOF gains (u, v, w, q, r), got shape {arr.shape} "
            f"({np.asarray(value).tolist()})"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name}: every gain must be finite and > 0, got {arr.tolist()}")
    return (float(arr[0]), float(arr[1]), float(arr[2]), float(arr[3]), float(arr[4]))


def _positive_scalar(name: str, value: float) -> float:
    val = float(value)
    if not math.isfinite(val) or val <= 0:
        raise ValueError(f"{name}: expected a finite value > 0, got {value}")
    return val


@dataclass(frozen=True)
class ObserverGains:
    """Gains of the three observers (Table 1 of the paper; docs/decisions.md "Observers").

    Every vector is ordered ``(u, v, w, q, r)``. Validated on construction: ``alpha1`` in
    the open interval (2/3, 1), every gain finite and > 0.
    """

    alpha1: float = 0.75
    """alpha_i1 of eq. (7), in (2/3, 1); alpha_i2 = 2 alpha_i1 - 1, alpha_i3 = 3 alpha_i1 - 2."""
    beta1: Vec5 = (20.0, 20.0, 20.0, 10.0, 10.0)
    """beta_i1 of eqs. (7), (67) and (68) (Table 1)."""
    beta2: Vec5 = (160.0, 160.0, 160.0, 80.0, 80.0)
    """beta_i2 of eqs. (7) and (68) (Table 1)."""
    beta3: Vec5 = (160.0, 160.0, 160.0, 80.0, 80.0)
    """beta_i3 of eq. (7) (Table 1)."""
    linear_a1: float = 2.0
    """a_i1 of the linear ESO (67): 2, both poles at -beta_i1 with a_i2 = 1 (docs/decisions.md
    "Observers")."""
    linear_a2: float = 1.0
    """a_i2 of the linear ESO (67) (1; docs/decisions.md "Observers")."""

    def __post_init__(self) -> None:
        alpha1 = float(self.alpha1)
        if not (math.isfinite(alpha1) and 2.0 / 3.0 < alpha1 < 1.0):
            raise ValueError(
                "alpha1: expected a value in the open interval (2/3, 1) (eq. (7)), "
                f"got {self.alpha1}"
            )
        object.__setattr__(self, "alpha1", alpha1)
        for name in ("beta1", "beta2", "beta3"):
            object.__setattr__(self, name, _gain_vector(name, getattr(self, name)))
        for name in ("linear_a1", "linear_a2"):
            object.__setattr__(self, name, _positive_scalar(name, getattr(self, name)))

    @property
    def alpha2(self) -> float:
        """alpha_i2 = 2 alpha_i1 - 1 of eq. (7), in (1/3, 1)."""
        return 2.0 * self.alpha1 - 1.0

    @property
    def alpha3(self) -> float:
        """alpha_i3 = 3 alpha_i1 - 2 of eq. (7), in (0, 1)."""
        return 3.0 * self.alpha1 - 2.0


class ObserverState(NamedTuple):
    """Read-only copies of the observer states of eq. (7) (each shape (5,))."""

    z1_hat: FloatArray
    """Estimate of the auxiliary variable z1 = M* nu + integral(nu)."""
    z2_hat: FloatArray
    """Estimate of the compound disturbance tau_d."""
    z3_hat: FloatArray
    """Estimate of d(tau_d)/dt (identically 0 for the second-order observers (67), (68))."""


#: Signature of the compiled block kernels:
#: ``kernel(p, form, gains (3, 5), exponents (3,), state (4, 5), nu_seq (n, 5),
#: forces (n, 5), tau (5,), dt, out (n, 5)) -> None``, ``forces`` from
#: :func:`nominal_force_seq`, which also checks the inputs finite. ``nu_seq`` may be a
#: strided view.
BlockKernel = Callable[..., None]


def _read_only(arr: FloatArray) -> FloatArray:
    out = arr.copy()
    out.flags.writeable = False
    return out


def _vector(name: str, value: ArrayLike) -> FloatArray:
    arr = np.ascontiguousarray(value, dtype=np.float64)
    if arr.shape != (5,):
        raise ValueError(f"{name}: expected shape (5,), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every value must be finite, got {arr.tolist()}")
    return arr


def _sequence(
    name: str, value: ArrayLike, n: int | None = None, check_finite: bool = True
) -> FloatArray:
    """``value`` as an (n, 5) float64 array, a strided view where possible (no copy).

    Finiteness is checked here unless the caller leaves it to the compiled kernel
    (:func:`finite_block`), which checks before any state changes.
    """
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 5 or arr.shape[0] < 1:
        raise ValueError(f"{name}: expected shape (n, 5) with n >= 1, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name}: expected {n} rows (one per step), got shape {arr.shape}")
    if check_finite and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every value must be finite")
    return arr


def validate_step(dt: float) -> float:
    """Return ``dt`` as a float if ``0 < dt <= MAX_OBSERVER_STEP``, else raise ValueError."""
    val = float(dt)
    if not math.isfinite(val) or val <= 0:
        raise ValueError(f"dt: expected a finite observer step > 0 s, got {dt}")
    if val > MAX_OBSERVER_STEP * (1.0 + 1e-12):
        raise ValueError(
            f"dt: observer step {dt} s is above the maximum {MAX_OBSERVER_STEP} s; the observers "
            "must run at the plant step, not the controller period (docs/decisions.md 'Observers')"
        )
    return val


class DisturbanceObserver(ABC):
    """One vehicle's compound-disturbance observer (common interface of (7), (67), (68)).

    Parameters
    ----------
    params
        The *nominal* vehicle parameters (the model the controllers know, docs/decisions.md
        "Vehicle": the plant may differ; the difference is part of ``tau_d``).
    gains
        Observer gains; Table 1 of the paper by default.

    Notes
    -----
    The state is initialised as after ``reset(0, 0)`` (vehicle at rest); call :meth:`reset`
    with the first measurement. See the module docstring for the timing convention and the
    discretisation.
    """

    #: Short name used by :func:`auvdmpc.observers.make_observer` and in result files.
    kind: ClassVar[str]
    #: Compiled block kernel of the subclass (wrapped in ``staticmethod``).
    _kernel: ClassVar[BlockKernel]

    def __init__(self, params: VehicleParameters, gains: ObserverGains | None = None) -> None:
        if not isinstance(params, VehicleParameters):
            raise ValueError(
                f"params: expected the nominal VehicleParameters, got {type(params).__name__}"
            )
        if gains is None:
            gains = ObserverGains()
        if not isinstance(gains, ObserverGains):
            raise ValueError(f"gains: expected an ObserverGains, got {type(gains).__name__}")
        self._params = params
        self._gains = gains
        self._packed = params.packed()
        self._form = coriolis_form_code(params)
        self._inertia = params.inertia_diagonal
        self._gain_matrix = np.ascontiguousarray(self._gain_rows(gains), dtype=np.float64)
        self._exponents = np.ascontiguousarray(self._exponent_values(gains), dtype=np.float64)
        # g*(eta) of eq. (5) vanishes identically for a neutrally buoyant vehicle with
        # CG = CB; only then may run() be called without poses.
        self._needs_pose = params.weight != params.buoyancy or params.bg_z != 0.0
        self._no_pose = np.zeros((1, 5))
        # The last step accepted by validate_step (run() is called every period with one).
        self._valid_step = math.nan
        self._state = np.zeros((4, 5))

    # -- subclass hooks ---------------------------------------------------------------------
    @staticmethod
    @abstractmethod
    def _gain_rows(gains: ObserverGains) -> FloatArray:
        """The (3, 5) gain array the subclass's kernel reads."""

    @staticmethod
    @abstractmethod
    def _exponent_values(gains: ObserverGains) -> FloatArray:
        """The (3,) exponent array the subclass's kernel reads."""

    # -- public interface -------------------------------------------------------------------
    @property
    def params(self) -> VehicleParameters:
        """The nominal vehicle parameters the observer uses."""
        return self._params

    @property
    def gains(self) -> ObserverGains:
        """The observer gains."""
        return self._gains

    @property
    def tau_d_hat(self) -> FloatArray:
        """Current estimate ``z2_hat`` of the compound disturbance, shape (5,), read-only copy."""
        return _read_only(self._state[ROW_Z2])

    @property
    def tau_d_hat_view(self) -> FloatArray:
        """The current estimate as a read-only view (5,), without a copy.

        It changes with the next ``update`` or ``run``: for a caller that reads it at once
        (the inner loop copies it into its own buffer), where :attr:`tau_d_hat` copies.
        """
        view = self._state[ROW_Z2]
        view.flags.writeable = False
        return view

    @property
    def state(self) -> ObserverState:
        """``(z1_hat, z2_hat, z3_hat)`` of eq. (7), read-only copies."""
        z1_hat = self._state[ROW_W] + self._state[ROW_INTEGRAL]
        z1_hat.flags.writeable = False
        return ObserverState(
            z1_hat=z1_hat,
            z2_hat=_read_only(self._state[ROW_Z2]),
            z3_hat=_read_only(self._state[ROW_Z3]),
        )

    def reset(self, eta: ArrayLike, nu: ArrayLike) -> None:
        """Initialise from the first measurement: ``z1_hat = z1(0)``, ``z2_hat = z3_hat = 0``.

        The integral of ``nu`` starts at 0 at this instant, so ``z1(0) = M* nu(0)`` and
        ``e1(0) = 0`` (docs/decisions.md "Observers"). ``eta`` does not enter the initial state;
        it is checked so that a malformed measurement fails here.
        """
        _vector("eta", eta)
        nu_arr = _vector("nu", nu)
        self._state[:] = 0.0
        self._state[ROW_W] = self._inertia * nu_arr

    def update(self, eta: ArrayLike, nu: ArrayLike, tau: ArrayLike, dt: float) -> FloatArray:
        """One forward-Euler step from ``t_k`` to ``t_k + dt``; return the new ``tau_d_hat``.

        Parameters
        ----------
        eta, nu
            Pose and body velocity measured at ``t_k``, shape (5,).
        tau
            Force and moment applied over ``[t_k, t_k + dt)``, shape (5,).
        dt
            Step [s], ``0 < dt <= MAX_OBSERVER_STEP``.

        Returns
        -------
        ndarray
            The estimate for ``t_k + dt``, shape (5,).
        """
        eta_seq = _vector("eta", eta)[None, :]
        nu_seq = _vector("nu", nu)[None, :]
        result = self._advance(nu_seq, _vector("tau", tau), validate_step(dt), eta_seq, None)
        assert result is not None  # every input was checked finite above
        return result[0]

    def run(
        self,
        nu_seq: ArrayLike,
        tau: ArrayLike,
        dt: float,
        eta_seq: ArrayLike | None = None,
        out: FloatArray | None = None,
    ) -> FloatArray:
        """``len(nu_seq)`` plant steps with ``tau`` held, in one compiled call.

        Parameters
        ----------
        nu_seq
            Body velocities measured at ``t_0 + j dt``, ``j = 0 .. n-1``, shape (n, 5).
        tau
            Force and moment held over the whole block (zero-order hold), shape (5,).
        dt
            Plant step [s], ``0 < dt <= MAX_OBSERVER_STEP``.
        eta_seq
            Poses at the same instants, shape (n, 5). May be omitted only when the nominal
            restoring forces ``g*`` vanish identically (W = B and CG = CB, the paper's
            assumption); otherwise ValueError.
        out
            Optional preallocated float64 array of shape (n, 5) to write the result to.

        Returns
        -------
        ndarray
            Shape (n, 5): row ``j`` is ``tau_d_hat`` for ``t_0 + (j + 1) dt``.
        """
        nu_arr = _sequence("nu_seq", nu_seq, check_finite=False)
        n = nu_arr.shape[0]
        if eta_seq is None:
            if self._needs_pose:
                raise ValueError(
                    "eta_seq: required for this vehicle because its nominal restoring forces "
                    f"g*(eta) are not zero (W = {self._params.weight}, B = "
                    f"{self._params.buoyancy}, bg_z = {self._params.bg_z})"
                )
            eta_arr = self._no_pose
        else:
            eta_arr = _sequence("eta_seq", eta_seq, n, check_finite=False)
        tau_arr = np.asarray(tau, dtype=np.float64)
        if tau_arr.shape != (5,):
            raise ValueError(f"tau: expected shape (5,), got shape {tau_arr.shape}")
        if dt != self._valid_step:
            self._valid_step = validate_step(dt)
        if out is not None and (
            not isinstance(out, np.ndarray)
            or out.shape != (n, 5)
            or out.dtype != np.float64
            or not out.flags.c_contiguous
        ):
            raise ValueError(
                f"out: expected a C-contiguous float64 array of shape ({n}, 5), got "
                f"{getattr(out, 'shape', type(out).__name__)}"
            )
        result = self._advance(nu_arr, tau_arr, self._valid_step, eta_arr, out)
        if result is None:
            # The kernel changed nothing; name the argument that is not finite.
            _sequence("nu_seq", nu_arr)
            _sequence("eta_seq", eta_arr)
            _vector("tau", tau_arr)
        assert result is not None
        return result

    # -- internals --------------------------------------------------------------------------
    def _advance(
        self,
        nu_seq: FloatArray,
        tau: FloatArray,
        dt: float,
        eta_seq: FloatArray,
        out: FloatArray | None,
    ) -> FloatArray | None:
        """Run the compiled kernel; None (state unchanged) when an input is not finite."""
        forces = np.empty((nu_seq.shape[0], 5))
        if not nominal_force_seq(self._packed, nu_seq, eta_seq, tau, forces):
            return None
        result = np.empty((nu_seq.shape[0], 5)) if out is None else out
        type(self)._kernel(
            self._packed,
            self._form,
            self._gain_matrix,
            self._exponents,
            self._state,
            nu_seq,
            forces,
            tau,
            dt,
            result,
        )
        return result

    def __repr__(self) -> str:
        return f"{type(self).__name__}(params={self._params.name!r}, gains={self._gains!r})"
