"""Frozen, validated settings of the controllers of Section 3 (Zhang et al., 2023).

Defaults are the paper's Table 1 and Section 4 values with the decisions of
docs/decisions.md (Laguerre off by default; the scenario files switch it on for scheme (a)).
Vectors are stored as tuples so that the settings are immutable and hashable; every
5-vector is ordered like the loop's inputs (``u, v, w, q, r`` for the outer loop and the
velocity bounds, ``X, Y, Z, M, N`` for forces).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

Vec5 = tuple[float, float, float, float, float]
JacobianMode = Literal["plan", "frozen"]
CollisionForm = Literal["robust", "midpoint", "paper"]
LaguerreWeight = Literal["parameters", "increments"]

#: Section 4 bounds of the paper (docs/decisions.md "Bounds").
PAPER_DU_V_MAX: Vec5 = (0.2, 0.1, 0.2, 0.05, 0.05)
PAPER_U_V_MAX: Vec5 = (1.5, 1.0, 1.0, 0.05, 0.2)
PAPER_DU_TAU_MAX: Vec5 = (50.0, 50.0, 100.0, 5.0, 5.0)
PAPER_TAU_MIN: Vec5 = (-200.0, -500.0, -500.0, -7.0, -10.0)
PAPER_TAU_MAX: Vec5 = (300.0, 500.0, 500.0, 7.0, 10.0)


PAPER_DU_V_MIN: Vec5 = (-0.2, -0.1, -0.2, -0.05, -0.05)
PAPER_U_V_MIN: Vec5 = (-1.5, -1.0, -1.0, -0.05, -0.2)
PAPER_DU_TAU_MIN: Vec5 = (-50.0, -50.0, -100.0, -5.0, -5.0)


def as_vec5(
    name: str, value: object, *, minimum: float | None = None, strict: bool = False
) -> Vec5:
    """Validate a 5-vector and return it as a tuple of floats.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like
        Five finite numbers.
    minimum : float, optional
        Lower limit of every entry.
    strict : bool
        Whether the limit is strict (``> minimum``) or not (``>= minimum``).

    Raises
    ------
    ValueError
        If the shape, finiteness or limit is violated.
    """
    arr = np.asarray(value, dtype=float)
    if arr.shape != (5,):
        raise ValueError(f"{name}: expected 5 values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every value must be finite, got {arr.tolist()}")
    if minimum is not None:
        bad = arr <= minimum if strict else arr < minimum
        if np.any(bad):
            op = ">" if strict else ">="
            raise ValueError(f"{name}: every value must be {op} {minimum}, got {arr.tolist()}")
    return (float(arr[0]), float(arr[1]), float(arr[2]), float(arr[3]), float(arr[4]))


def _positive_float(name: str, value: object, *, allow_zero: bool = False) -> float:
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(out) or out < 0 or (out == 0 and not allow_zero):
        need = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name}: expected a finite value {need}, got {value!r}")
    return out


def _positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or int(value) < 1:
        raise ValueError(f"{name}: expected an integer >= 1, got {value!r}")
    return int(value)


def _ordered(lo_name: str, lo: Vec5, hi_name: str, hi: Vec5) -> None:
    for p in range(5):
        if lo[p] > hi[p]:
            raise ValueError(
                f"{lo_name}, {hi_name}: expected {lo_name} <= {hi_name}, got {lo[p]} > {hi[p]} "
                f"at index {p}"
            )


def _increment_bounds(lo_name: str, lo: Vec5, hi_name: str, hi: Vec5) -> None:
    # Zero increments (after Nc, or when holding the previous value on a fallback) must be
    # admissible, so each increment interval has to contain 0.
    _ordered(lo_name, lo, hi_name, hi)
    for p in range(5):
        if lo[p] > 0 or hi[p] < 0:
            raise ValueError(
                f"{lo_name}, {hi_name}: expected {lo_name} <= 0 <= {hi_name} (a zero increment "
                f"must be admissible), got [{lo[p]}, {hi[p]}] at index {p}"
            )


def _samples(value: object, Np: int) -> tuple[int, ...] | None:
    if value is None:
        return None
    try:
        raw = [int(v) for v in value]  # type: ignore[attr-defined]
        exact = all(float(v) == int(v) for v in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise ValueError(
            "constraint_sample_indices: expected None or a sequence of sample indices, "
            f"got {value!r}"
        ) from None
    if not exact or any(v < 0 or v >= Np for v in raw):
        raise ValueError(
            f"constraint_sample_indices: expected integer indices in [0, Np - 1] = [0, {Np - 1}], "
            f"got {value!r}"
        )
    # Sample 0 carries the applied move, which must always respect the bounds.
    return tuple(sorted({0, *raw}))


@dataclass(frozen=True)
class LaguerreSettings:
    """Laguerre parameterisation of the increments of one loop, eqs. (43)-(53).

    docs/decisions.md "Laguerre": scheme (a) uses ``a = 0.7`` and ``M = 3`` for every input and
    the increments run over the whole prediction horizon Np.
    """

    a: Vec5 = (0.7, 0.7, 0.7, 0.7, 0.7)
    """Pole ``a_p`` of each input, ``0 <= a_p < 1`` (eq. 43)."""
    M: tuple[int, int, int, int, int] = (3, 3, 3, 3, 3)
    """Number of Laguerre terms ``M_p >= 1`` of each input (eq. 46)."""
    weight: LaguerreWeight = "parameters"
    """Increment weight: ``'parameters'`` applies R to the parameter vector K as eq. (52)
    does (exact for the infinite-horizon sum of R-weighted increments by orthonormality
    (44)); ``'increments'`` applies R to the actual increments over the horizon."""

    def __post_init__(self) -> None:
        a = as_vec5("laguerre.a", self.a, minimum=0.0)
        for p, value in enumerate(a):
            if value >= 1.0:
                raise ValueError(f"laguerre.a: expected 0 <= a < 1, got {value} at index {p}")
        raw_m = tuple(self.M)
        if len(raw_m) != 5:
            raise ValueError(f"laguerre.M: expected 5 integers, got {self.M!r}")
        orders = tuple(_positive_int(f"laguerre.M[{p}]", m) for p, m in enumerate(raw_m))
        if self.weight not in ("parameters", "increments"):
            raise ValueError(
                f"laguerre.weight: expected 'parameters' or 'increments', got {self.weight!r}"
            )
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "M", orders)

    def check_horizon(self, Np: int) -> None:
        """Reject more Laguerre terms than horizon samples (the columns become dependent).

        Raises
        ------
        ValueError
            If some ``M_p > Np``.
        """
        if max(self.M) > Np:
            raise ValueError(
                f"laguerre.M: expected every M_p <= Np = {Np} (more terms than samples are "
                f"linearly dependent), got {self.M}"
            )


@dataclass(frozen=True)
class CollisionSettings:
    """Soft collision avoidance of eqs. (26)-(28), docs/decisions.md "Outer loop"."""

    enabled: bool = True
    """Whether collision-avoidance rows are added to the QP at all."""
    r_s: float = 3.0
    """Minimum allowed distance r_s between two vehicles [m] (eq. 26)."""
    r_d: float = 6.0
    """Detection radius r_d [m]: a vehicle whose nominal predicted trajectory comes within
    r_d of this vehicle's nominal at some horizon sample is in Xi_i, and the constraint
    is imposed at those samples (docs/decisions.md "Outer loop")."""
    form: CollisionForm = "robust"
    """``'robust'``: each vehicle keeps the real distance r_s against its neighbour's
    uncertain position, ``n^T (p_i - y_hat_j) >= R_j(a, l)`` (docs/safety.md, the
    default); ``'midpoint'``: mutual half-plane through the midpoint of the nominal
    positions, ``n^T (p_i - (pbar_i + pbar_j)/2) >= r_s/2 + margin`` (docs/decisions.md
    "Outer loop");
    ``'paper'``: eq. (27), ``n^T (p_i - pbar_j) >= r_s`` (unsafe under simultaneous
    Jacobi updates, docs/decisions.md "Outer loop")."""
    margin: float = 0.2
    """Extra clearance of the midpoint form [m] (absorbs the inner loop reaching v(k) at the
    end of the step only, docs/decisions.md "Outer loop")."""
    penalty: float = 1.0e7
    """Exact (L1) penalty per metre of the shared slack s (linear term ``penalty * s``)."""
    slack_weight: float = 1.0
    """Small quadratic weight ``slack_weight * s^2 / 2`` that keeps the QP Hessian positive
    definite; it does not change the solution while the hard constraints are feasible with
    multipliers below ``penalty``."""
    tube: float = 0.35
    """Robust form: eps, the largest distance of a real path from the straight segment of
    its own plan within a period [m] (docs/safety.md "Assumptions", A1)."""
    anchor: float = 0.35
    """Robust form: eps_1 <= tube, the largest ||p(k) - y(k|k-1)|| [m] (A1)."""
    heading_anchor: float = 0.04
    """Robust form: largest |theta(k) - theta(k|k-1)| + |psi(k) - psi(k|k-1)| [rad] (A1)."""
    commitment: float = 0.05
    """Robust form: delta, each new plan keeps its lead-l sample within delta l per axis of
    the previous plan translated by the re-anchoring (a hard row of the outer QP; 0: none)
    [m] (A4)."""
    pitch_max: float = 0.5
    """Robust form: |theta| the vehicles stay below [rad] (A2)."""
    guarantee_leads: int = 1
    """Robust form: G, the leads whose rows carry the full radius R(a, l)."""
    backup_tolerance: float = 1.0e-3
    """Robust form: slack [m] above which the rows did not hold and the backup decides."""
    velocity_tube: float = 0.2
    """Robust form, scheme (c): the single loop's velocity rows (24) on u, v, w at lead 1
    are tightened by this share of each bound's half-width (u_max - u_min) / 2, its
    one-period velocity prediction error, so that the realised velocity keeps (24) (A2;
    docs/safety.md "Scheme (c)")."""
    velocity_tube_growth: float = 0.2
    """Robust form, scheme (c): the tube's share grows by this much per lead, the
    prediction error a lead further on; at least ``velocity_tube``, so that the first
    lead's rows stay feasible from period to period (a period's error, carried one period
    on, shrinks by the damping: docs/safety.md "Scheme (c)")."""
    velocity_tube_max: float = 0.6
    """Robust form, scheme (c): the share the tube on u, v, w stops growing at (< 1)."""
    rate_tube: float = 0.1
    """Robust form, scheme (c): the rows on q, r are tightened by this share (< 1) of
    their half-width, at every lead."""

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool | np.bool_):
            raise ValueError(f"collision.enabled: expected a bool, got {self.enabled!r}")
        object.__setattr__(self, "enabled", bool(self.enabled))
        r_s = _positive_float("collision.r_s", self.r_s)
        r_d = _positive_float("collision.r_d", self.r_d)
        if r_d < r_s:
            raise ValueError(f"collision.r_d: expected r_d >= r_s = {r_s}, got {r_d}")
        if self.form not in ("robust", "midpoint", "paper"):
            raise ValueError(
                f"collision.form: expected 'robust', 'midpoint' or 'paper', got {self.form!r}"
            )
        object.__setattr__(self, "r_s", r_s)
        object.__setattr__(self, "r_d", r_d)
        object.__setattr__(
            self, "margin", _positive_float("collision.margin", self.margin, allow_zero=True)
        )
        object.__setattr__(self, "penalty", _positive_float("collision.penalty", self.penalty))
        object.__setattr__(
            self, "slack_weight", _positive_float("collision.slack_weight", self.slack_weight)
        )
        for name in (
            "tube",
            "anchor",
            "heading_anchor",
            "commitment",
            "backup_tolerance",
            "velocity_tube",
            "velocity_tube_growth",
            "velocity_tube_max",
            "rate_tube",
        ):
            value = _positive_float(f"collision.{name}", getattr(self, name), allow_zero=True)
            object.__setattr__(self, name, value)
        if self.velocity_tube_max < self.velocity_tube:
            raise ValueError(
                f"collision.velocity_tube_max: expected >= velocity_tube = {self.velocity_tube}, "
                f"got {self.velocity_tube_max}"
            )
        for name in ("velocity_tube_max", "rate_tube"):
            if getattr(self, name) >= 1.0:
                raise ValueError(
                    f"collision.{name}: expected a share < 1 of the bounds' half-width, "
                    f"got {getattr(self, name)}"
                )
        if self.anchor > self.tube:
            raise ValueError(
                f"collision.anchor: expected anchor <= tube = {self.tube}, got {self.anchor}"
            )
        pitch = _positive_float("collision.pitch_max", self.pitch_max)
        if pitch >= math.pi / 2:
            raise ValueError(f"collision.pitch_max: expected a value < pi/2, got {pitch}")
        object.__setattr__(self, "pitch_max", pitch)
        object.__setattr__(
            self,
            "guarantee_leads",
            _positive_int("collision.guarantee_leads", self.guarantee_leads),
        )

    @property
    def robust(self) -> bool:
        """Whether the safety layer's robust rows are used (docs/safety.md)."""
        return self.enabled and self.form == "robust"


@dataclass(frozen=True)
class TerminalSettings:
    """Soft terminal constraint of Section 3.5 on the terminal velocity error.

    docs/decisions.md "Terminal constraint": ``x_iv(k + Np2) = 0`` read literally would stop the
    vehicle, so the option constrains ``nu(k + Np2|k) - v_ref(k + Np2)`` to zero instead,
    softly (one shared L-infinity slack with an exact penalty), off by default.
    """

    enabled: bool = False
    """Whether the terminal rows ``|nu_p(k+Np|k) - v_ref,p(k+Np)| <= s`` are added."""
    penalty: float = 1.0e4
    """Exact penalty per unit of the terminal slack s (m/s or rad/s)."""
    slack_weight: float = 1.0e-6
    """Quadratic weight on the terminal slack keeping the Hessian positive definite."""

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool | np.bool_):
            raise ValueError(f"terminal.enabled: expected a bool, got {self.enabled!r}")
        object.__setattr__(self, "enabled", bool(self.enabled))
        object.__setattr__(self, "penalty", _positive_float("terminal.penalty", self.penalty))
        object.__setattr__(
            self, "slack_weight", _positive_float("terminal.slack_weight", self.slack_weight)
        )


def _common_horizon(Ts: object, Np: object, Nc: object) -> tuple[float, int, int]:
    ts = _positive_float("Ts", Ts)
    np_ = _positive_int("Np", Np)
    nc = _positive_int("Nc", Nc)
    if nc > np_:
        raise ValueError(f"Nc: expected Nc <= Np = {np_}, got {nc}")
    return ts, np_, nc


def _check_laguerre(value: object, Np: int) -> None:
    if value is None:
        return
    if not isinstance(value, LaguerreSettings):
        raise ValueError(f"laguerre: expected None or a LaguerreSettings, got {value!r}")
    value.check_horizon(Np)


@dataclass(frozen=True)
class OuterLoopSettings:
    """Outer (kinematic) loop of eqs. (18)-(33)."""

    Ts: float = 0.5
    """Sampling period T_s [s] of the discretisation (18)."""
    Np: int = 20
    """Prediction horizon N_p1 (Table 1)."""
    Nc: int = 8
    """Control horizon N_c1 of the standard form (increments zero after it); the Laguerre
    form runs its increments over the whole Np (docs/decisions.md "Laguerre")."""
    Q_f: Vec5 = (100.0, 100.0, 100.0, 100.0, 100.0)
    """Diagonal of Q_if, the weight on y - y_if (eq. 30), > 0."""
    Q_n: Vec5 = (100.0, 100.0, 100.0, 10.0, 10.0)
    """Diagonal of Q_ij, the weight on y - y_ij per neighbour, times a_ij (eq. 30), >= 0."""
    R: Vec5 = (0.01, 0.01, 0.01, 0.01, 0.01)
    """Diagonal of R_i1 on the velocity increments (eq. 30), or on K (eq. 52), > 0."""
    du_min: Vec5 = PAPER_DU_V_MIN
    """Lower bound of the velocity increments (eq. 25), <= 0."""
    du_max: Vec5 = PAPER_DU_V_MAX
    """Upper bound of the velocity increments (eq. 25), >= 0."""
    u_min: Vec5 = PAPER_U_V_MIN
    """Lower bound of the commanded velocity (eq. 24)."""
    u_max: Vec5 = PAPER_U_V_MAX
    """Upper bound of the commanded velocity (eq. 24)."""
    laguerre: LaguerreSettings | None = None
    """Laguerre parameterisation (eqs. 43-53) or None for the standard increments (22)."""
    constraint_sample_indices: tuple[int, ...] | None = None
    """Horizon samples i (0-based: du(k+i), v(k+i), y(k+i+1)) where (24), (25) are imposed;
    None = every sample (docs/decisions.md "Laguerre"). Sample 0 is always included."""
    jacobian: JacobianMode = "plan"
    """``'plan'``: J along the vehicle's own previous plan, shifted (docs/decisions.md
    "Outer loop");
    ``'frozen'``: J(eta(k)) over the whole horizon as in (19)."""
    collision: CollisionSettings = field(default_factory=CollisionSettings)
    """Collision-avoidance settings (eqs. 26-28)."""

    def __post_init__(self) -> None:
        ts, np_, nc = _common_horizon(self.Ts, self.Np, self.Nc)
        object.__setattr__(self, "Ts", ts)
        object.__setattr__(self, "Np", np_)
        object.__setattr__(self, "Nc", nc)
        object.__setattr__(self, "Q_f", as_vec5("Q_f", self.Q_f, minimum=0.0, strict=True))
        object.__setattr__(self, "Q_n", as_vec5("Q_n", self.Q_n, minimum=0.0))
        object.__setattr__(self, "R", as_vec5("R", self.R, minimum=0.0, strict=True))
        for name in ("du_min", "du_max", "u_min", "u_max"):
            object.__setattr__(self, name, as_vec5(name, getattr(self, name)))
        _increment_bounds("du_min", self.du_min, "du_max", self.du_max)
        _ordered("u_min", self.u_min, "u_max", self.u_max)
        _check_laguerre(self.laguerre, np_)
        object.__setattr__(
            self, "constraint_sample_indices", _samples(self.constraint_sample_indices, np_)
        )
        if self.jacobian not in ("plan", "frozen"):
            raise ValueError(f"jacobian: expected 'plan' or 'frozen', got {self.jacobian!r}")
        if not isinstance(self.collision, CollisionSettings):
            raise ValueError(f"collision: expected a CollisionSettings, got {self.collision!r}")


@dataclass(frozen=True)
class InnerLoopSettings:
    """Inner (dynamic) loop of eqs. (34)-(42) and (50)-(53)."""

    Ts: float = 0.5
    """Sampling period T_s [s] of the discretisation (34)."""
    Np: int = 10
    """Prediction horizon N_p2 (Table 1)."""
    Nc: int = 5
    """Control horizon N_c2 of the standard form; the Laguerre form uses the whole Np."""
    Q: Vec5 = (10.0, 10.0, 10.0, 10.0, 10.0)
    """Diagonal of Q_iv on the velocity error (eq. 41), > 0."""
    R: Vec5 = (1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4)
    """Diagonal of R_i2 on the force increments (eq. 41) or on K (eq. 52), > 0.
    docs/decisions.md "Inner loop": Table 1's 0.1 diverges in the cascade; 1e-4 is shipped."""
    du_min: Vec5 = PAPER_DU_TAU_MIN
    """Lower bound of the force increments (eq. 38), <= 0."""
    du_max: Vec5 = PAPER_DU_TAU_MAX
    """Upper bound of the force increments (eq. 38), >= 0."""
    tau_min: Vec5 = PAPER_TAU_MIN
    """Lower actuator limit (eq. 39) [N, N m]."""
    tau_max: Vec5 = PAPER_TAU_MAX
    """Upper actuator limit (eq. 39) [N, N m]."""
    laguerre: LaguerreSettings | None = None
    """Laguerre parameterisation (eqs. 47-53) or None for the standard increments."""
    constraint_sample_indices: tuple[int, ...] | None = None
    """Horizon samples (0-based) where (38), (39) are imposed; None = every sample.
    Sample 0 is always included."""
    terminal: TerminalSettings = field(default_factory=TerminalSettings)
    """Soft terminal velocity-error constraint (Section 3.5, docs/decisions.md
    "Terminal constraint")."""

    def __post_init__(self) -> None:
        ts, np_, nc = _common_horizon(self.Ts, self.Np, self.Nc)
        object.__setattr__(self, "Ts", ts)
        object.__setattr__(self, "Np", np_)
        object.__setattr__(self, "Nc", nc)
        object.__setattr__(self, "Q", as_vec5("Q", self.Q, minimum=0.0, strict=True))
        object.__setattr__(self, "R", as_vec5("R", self.R, minimum=0.0, strict=True))
        for name in ("du_min", "du_max", "tau_min", "tau_max"):
            object.__setattr__(self, name, as_vec5(name, getattr(self, name)))
        _increment_bounds("du_min", self.du_min, "du_max", self.du_max)
        _ordered("tau_min", self.tau_min, "tau_max", self.tau_max)
        _check_laguerre(self.laguerre, np_)
        object.__setattr__(
            self, "constraint_sample_indices", _samples(self.constraint_sample_indices, np_)
        )
        if not isinstance(self.terminal, TerminalSettings):
            raise ValueError(f"terminal: expected a TerminalSettings, got {self.terminal!r}")


@dataclass(frozen=True)
class SingleLoopSettings:
    """Scheme (c): the standard single-loop DMPC (docs/decisions.md "Simulation").

    State ``[eta; nu; tau(k-1)]``, force increments as inputs, no disturbance estimate;
    horizons and position weights of the outer loop, R_i2 and the force bounds of the inner
    loop, the velocity bounds (24) as soft constraints. :meth:`from_loops` builds it.
    """

    Ts: float = 0.5
    """Sampling period T_s [s]."""
    Np: int = 20
    """Prediction horizon (N_p1 of the outer loop)."""
    Nc: int = 8
    """Control horizon (N_c1 of the outer loop)."""
    Q_f: Vec5 = (100.0, 100.0, 100.0, 100.0, 100.0)
    """Diagonal of Q_if on y - y_if, > 0."""
    Q_n: Vec5 = (100.0, 100.0, 100.0, 10.0, 10.0)
    """Diagonal of Q_ij on y - y_ij per neighbour (times a_ij), >= 0."""
    R: Vec5 = (1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4)
    """Diagonal of R_i2 on the force increments (or on K), > 0."""
    du_min: Vec5 = PAPER_DU_TAU_MIN
    """Lower bound of the force increments (eq. 38), <= 0."""
    du_max: Vec5 = PAPER_DU_TAU_MAX
    """Upper bound of the force increments (eq. 38), >= 0."""
    tau_min: Vec5 = PAPER_TAU_MIN
    """Lower actuator limit (eq. 39)."""
    tau_max: Vec5 = PAPER_TAU_MAX
    """Upper actuator limit (eq. 39)."""
    u_min: Vec5 = PAPER_U_V_MIN
    """Lower velocity bound (eq. 24), imposed softly on the predicted nu."""
    u_max: Vec5 = PAPER_U_V_MAX
    """Upper velocity bound (eq. 24), imposed softly on the predicted nu."""
    velocity_penalty: float = 1.0e7
    """Exact penalty per m/s (or rad/s) of the shared velocity-bound slack."""
    velocity_slack_weight: float = 1.0
    """Quadratic weight on the velocity slack (keeps the Hessian positive definite)."""
    laguerre: LaguerreSettings | None = None
    """Optional Laguerre parameterisation of the force increments over the whole Np."""
    constraint_sample_indices: tuple[int, ...] | None = None
    """Horizon samples (0-based) where the bounds are imposed; None = every sample."""
    jacobian: JacobianMode = "plan"
    """J along the previous plan (``'plan'``) or frozen at eta(k) (``'frozen'``)."""
    collision: CollisionSettings = field(default_factory=CollisionSettings)
    """Collision avoidance, exactly as in the outer loop."""
    dv_min: Vec5 = PAPER_DU_V_MIN
    """Lower per-period velocity change every vehicle's plan keeps (eq. (25) of the outer
    loop); read only by the robust collision rows (A2 of docs/safety.md)."""
    dv_max: Vec5 = PAPER_DU_V_MAX
    """Upper per-period velocity change (see ``dv_min``)."""

    def __post_init__(self) -> None:
        ts, np_, nc = _common_horizon(self.Ts, self.Np, self.Nc)
        object.__setattr__(self, "Ts", ts)
        object.__setattr__(self, "Np", np_)
        object.__setattr__(self, "Nc", nc)
        object.__setattr__(self, "Q_f", as_vec5("Q_f", self.Q_f, minimum=0.0, strict=True))
        object.__setattr__(self, "Q_n", as_vec5("Q_n", self.Q_n, minimum=0.0))
        object.__setattr__(self, "R", as_vec5("R", self.R, minimum=0.0, strict=True))
        for name in (
            "du_min",
            "du_max",
            "tau_min",
            "tau_max",
            "u_min",
            "u_max",
            "dv_min",
            "dv_max",
        ):
            object.__setattr__(self, name, as_vec5(name, getattr(self, name)))
        _increment_bounds("du_min", self.du_min, "du_max", self.du_max)
        _increment_bounds("dv_min", self.dv_min, "dv_max", self.dv_max)
        _ordered("tau_min", self.tau_min, "tau_max", self.tau_max)
        _ordered("u_min", self.u_min, "u_max", self.u_max)
        object.__setattr__(
            self, "velocity_penalty", _positive_float("velocity_penalty", self.velocity_penalty)
        )
        object.__setattr__(
            self,
            "velocity_slack_weight",
            _positive_float("velocity_slack_weight", self.velocity_slack_weight),
        )
        _check_laguerre(self.laguerre, np_)
        object.__setattr__(
            self, "constraint_sample_indices", _samples(self.constraint_sample_indices, np_)
        )
        if self.jacobian not in ("plan", "frozen"):
            raise ValueError(f"jacobian: expected 'plan' or 'frozen', got {self.jacobian!r}")
        if not isinstance(self.collision, CollisionSettings):
            raise ValueError(f"collision: expected a CollisionSettings, got {self.collision!r}")

    @property
    def velocity_rows_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The bounds of the velocity rows (24) at leads 1..Np, (Np, 5) each: (u_min,
        u_max), in the robust form tightened on u, v, w by the share ``collision.
        velocity_tube`` of each half-width at lead 1, growing by ``velocity_tube_growth``
        per lead up to ``velocity_tube_max``, and on q, r by the share ``rate_tube``
        (docs/safety.md "Scheme (c)")."""
        col = self.collision
        share = np.zeros((self.Np, 5))
        if col.form == "robust":
            lead = np.arange(self.Np, dtype=float)
            share[:, :3] = np.minimum(
                col.velocity_tube + col.velocity_tube_growth * lead, col.velocity_tube_max
            )[:, None]
            share[:, 3:] = col.rate_tube
        tube = share * (np.array(self.u_max) - np.array(self.u_min)) / 2.0
        return np.array(self.u_min) + tube, np.array(self.u_max) - tube

    @classmethod
    def from_loops(
        cls,
        outer: OuterLoopSettings,
        inner: InnerLoopSettings,
        laguerre: LaguerreSettings | None = None,
        velocity_penalty: float = 1.0e7,
    ) -> SingleLoopSettings:
        """Combine the dual-loop settings as scheme (c) does (docs/decisions.md "Simulation").

        Horizons, Q_f, Q_n, J mode, velocity bounds, constraint samples and collision
        settings come from ``outer``; R (R_i2) and the force bounds from ``inner``.
        The outer and inner periods must agree.

        Raises
        ------
        ValueError
            If ``outer.Ts != inner.Ts``.
        """
        if not math.isclose(outer.Ts, inner.Ts):
            raise ValueError(
                f"Ts: the single loop needs one period, got outer {outer.Ts} and inner {inner.Ts}"
            )
        return cls(
            Ts=outer.Ts,
            Np=outer.Np,
            Nc=outer.Nc,
            Q_f=outer.Q_f,
            Q_n=outer.Q_n,
            R=inner.R,
            du_min=inner.du_min,
            du_max=inner.du_max,
            tau_min=inner.tau_min,
            tau_max=inner.tau_max,
            u_min=outer.u_min,
            u_max=outer.u_max,
            velocity_penalty=velocity_penalty,
            laguerre=laguerre,
            constraint_sample_indices=outer.constraint_sample_indices,
            jacobian=outer.jacobian,
            collision=outer.collision,
            dv_min=outer.du_min,
            dv_max=outer.du_max,
        )
