"""Reference trajectories of the virtual leader, with analytic first and second derivatives.

Every reference is a path ``p(t) = [x_r, y_r, z_r]`` in the NED earth frame; the attitude
follows the path tangent (docs/decisions.md "Reference and formation"):

* ``psi_r = atan2(y_r', x_r')``, unwrapped, i.e. continuous in t. Each class derives the
  unwrapped branch from its own geometry, never from the requested sample, so the same t
  always gives the same psi_r whatever other times are asked with it.
* ``theta_r = atan2(-z_r', sqrt(x_r'^2 + y_r'^2))`` (NED: climbing, z decreasing, is
  nose up, theta > 0, as eq. (3) implies with z_dot = -sin(theta) u).

The angle rates and accelerations follow from the position derivatives up to third order
(:func:`_tangent_angles`), so ``evaluate`` returns exact values of
``eta_r = [x_r, y_r, z_r, theta_r, psi_r]``, ``eta_r_dot`` and ``eta_r_ddot`` (Assumption 2
of the paper: smooth and bounded).

Implementations: :class:`Helix` (eq. (66), the default), :class:`Line`,
:class:`Lemniscate` (lemniscate of Gerono) and :class:`Waypoints` (piecewise-linear with
smoothly blended corners); :func:`make_reference` builds one by name.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
ReferenceSample = tuple[FloatArray, FloatArray, FloatArray]
#: Position p and its time derivatives p', p'', p''' (each (n, 3)) and the unwrapped psi (n,).
PathSample = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]

#: A tangent whose horizontal part is below this fraction of the speed counts as vertical:
#: psi_r is undefined there and theta_r = +-pi/2 makes J(eta) of eq. (3) singular.
_VERTICAL_TOLERANCE = 1e-6


class Reference(Protocol):
    """What the controllers need from a virtual leader (docs/architecture.md)."""

    def evaluate(self, t: ArrayLike) -> ReferenceSample:
        """Return ``(eta_r, eta_r_dot, eta_r_ddot)``, each ``(len(t), 5)``."""
        ...


def _wrap_to_pi(angle: FloatArray) -> FloatArray:
    """Wrap angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def _as_times(t: ArrayLike) -> FloatArray:
    arr = np.asarray(t, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ValueError(f"t: expected a scalar or a 1-D array of times, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("t: every time must be finite")
    return arr


def _finite(name: str, value: object, *, positive: bool = False, nonzero: bool = False) -> float:
    val = float(value)  # type: ignore[arg-type]
    if not math.isfinite(val):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    if positive and val <= 0:
        raise ValueError(f"{name}: expected a value > 0, got {val}")
    if nonzero and val == 0:
        raise ValueError(f"{name}: expected a nonzero value, got {val}")
    return val


def _vector(name: str, value: object, size: int) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise ValueError(f"{name}: expected {size} values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every value must be finite, got {arr.tolist()}")
    return tuple(float(a) for a in arr)


def _tangent_angles(
    d1: FloatArray, d2: FloatArray, d3: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """theta_r and its two derivatives, and the two derivatives of psi_r, from p', p'', p'''.

    With ``h = sqrt(x'^2 + y'^2)``: ``psi_dot = (x' y'' - y' x'') / h^2``,
    ``psi_ddot = (x' y''' - y' x''') / h^2 - 2 (x' y'' - y' x'') (x' x'' + y' y'') / h^4``;
    ``theta = atan2(a, h)`` with ``a = -z'``, so ``theta_dot = (h a' - a h') / (a^2 + h^2)``
    and ``theta_ddot`` by the quotient rule (``h' = (x' x'' + y' y'') / h``).
    """
    x1, y1, z1 = d1[:, 0], d1[:, 1], d1[:, 2]
    x2, y2, z2 = d2[:, 0], d2[:, 1], d2[:, 2]
    x3, y3, z3 = d3[:, 0], d3[:, 1], d3[:, 2]
    h2 = x1 * x1 + y1 * y1
    h = np.sqrt(h2)
    cross12 = x1 * y2 - y1 * x2
    dot12 = x1 * x2 + y1 * y2
    psi_dot = cross12 / h2
    psi_ddot = (x1 * y3 - y1 * x3) / h2 - 2.0 * cross12 * dot12 / (h2 * h2)

    a, a1, a2 = -z1, -z2, -z3
    b1 = dot12 / h
    b2 = (x2 * x2 + y2 * y2 + x1 * x3 + y1 * y3) / h - dot12 * dot12 / (h2 * h)
    s = a * a + h2
    num = h * a1 - a * b1
    theta = np.arctan2(a, h)
    theta_dot = num / s
    theta_ddot = (h * a2 - a * b2) / s - num * 2.0 * (a * a1 + h * b1) / (s * s)
    return theta, theta_dot, theta_ddot, psi_dot, psi_ddot


class _TangentReference(ABC):
    """Shared ``evaluate``: attitude from the tangent of ``_path`` (module docstring)."""

    @abstractmethod
    def _path(self, t: FloatArray) -> PathSample:
        """Position, its first three derivatives and the unwrapped psi_r at times t."""

    def evaluate(self, t: ArrayLike) -> ReferenceSample:
        """Reference pose and its derivatives at times ``t``.

        Parameters
        ----------
        t : float or array_like, shape (n,)
            Times [s]; a scalar gives ``n = 1``.

        Returns
        -------
        eta_r, eta_r_dot, eta_r_ddot : ndarray, shape (n, 5)
            ``[x_r, y_r, z_r, theta_r, psi_r]`` (psi_r unwrapped) and its first and second
            time derivatives, all analytic.
        """
        times = _as_times(t)
        p, d1, d2, d3, psi = self._path(times)
        theta, theta_dot, theta_ddot, psi_dot, psi_ddot = _tangent_angles(d1, d2, d3)
        n = times.shape[0]
        eta = np.empty((n, 5))
        eta_dot = np.empty((n, 5))
        eta_ddot = np.empty((n, 5))
        eta[:, :3] = p
        eta[:, 3] = theta
        eta[:, 4] = psi
        eta_dot[:, :3] = d1
        eta_dot[:, 3] = theta_dot
        eta_dot[:, 4] = psi_dot
        eta_ddot[:, :3] = d2
        eta_ddot[:, 3] = theta_ddot
        eta_ddot[:, 4] = psi_ddot
        return eta, eta_dot, eta_ddot


@dataclass(frozen=True)
class Helix(_TangentReference):
    """Helix of eq. (66): ``x = x0 + R cos(w t)``, ``y = y0 + R sin(w t)``, ``z = z_rate t + z0``.

    The defaults are the paper's values (R = 30 m, w = 0.005 pi rad/s, z0 = -3 m,
    z_rate = -0.05 m/s). The heading is analytic and continuous:
    ``psi_r = w t + sign(w) pi / 2``; the pitch is constant,
    ``theta_r = atan2(-z_rate, R |w|)``.
    """

    radius: float = 30.0
    """R [m], > 0."""
    omega: float = 0.005 * math.pi
    """Angular rate w [rad/s], nonzero (negative turns clockwise seen from above)."""
    z0: float = -3.0
    """Depth at t = 0 [m]."""
    z_rate: float = -0.05
    """Vertical rate dz/dt [m/s] (NED: negative climbs)."""
    x0: float = 0.0
    """Centre x [m]."""
    y0: float = 0.0
    """Centre y [m]."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _finite("helix.radius", self.radius, positive=True))
        object.__setattr__(self, "omega", _finite("helix.omega", self.omega, nonzero=True))
        for name in ("z0", "z_rate", "x0", "y0"):
            object.__setattr__(self, name, _finite(f"helix.{name}", getattr(self, name)))

    def _path(self, t: FloatArray) -> PathSample:
        r, w = self.radius, self.omega
        c = np.cos(w * t)
        s = np.sin(w * t)
        n = t.shape[0]
        p = np.empty((n, 3))
        d1 = np.empty((n, 3))
        d2 = np.empty((n, 3))
        d3 = np.empty((n, 3))
        p[:, 0] = self.x0 + r * c
        p[:, 1] = self.y0 + r * s
        p[:, 2] = self.z0 + self.z_rate * t
        d1[:, 0] = -r * w * s
        d1[:, 1] = r * w * c
        d1[:, 2] = self.z_rate
        d2[:, 0] = -r * w * w * c
        d2[:, 1] = -r * w * w * s
        d2[:, 2] = 0.0
        d3[:, 0] = r * w**3 * s
        d3[:, 1] = -r * w**3 * c
        d3[:, 2] = 0.0
        psi = w * t + math.copysign(0.5 * math.pi, w)
        return p, d1, d2, d3, psi


@dataclass(frozen=True)
class Line(_TangentReference):
    """Straight line ``p(t) = start + velocity t`` with constant attitude.

    ``velocity`` must have a horizontal part: a vertical line has no heading.
    """

    start: tuple[float, float, float]
    """Position at t = 0 [m], earth frame."""
    velocity: tuple[float, float, float]
    """Constant earth-frame velocity [m/s]."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _vector("line.start", self.start, 3))
        vel = _vector("line.velocity", self.velocity, 3)
        speed = math.sqrt(sum(v * v for v in vel))
        if speed == 0 or math.hypot(vel[0], vel[1]) < _VERTICAL_TOLERANCE * speed:
            raise ValueError(
                f"line.velocity: expected a velocity with a horizontal part (psi_r comes from "
                f"atan2(y', x')), got {list(vel)}"
            )
        object.__setattr__(self, "velocity", vel)

    def _path(self, t: FloatArray) -> PathSample:
        vel = np.asarray(self.velocity)
        n = t.shape[0]
        p = np.asarray(self.start) + t[:, None] * vel
        d1 = np.broadcast_to(vel, (n, 3)).copy()
        zeros = np.zeros((n, 3))
        psi = np.full(n, math.atan2(vel[1], vel[0]))
        return p, d1, zeros, zeros.copy(), psi


@dataclass(frozen=True)
class Lemniscate(_TangentReference):
    """Figure eight at constant depth: the lemniscate of Gerono.

    ``x = x_c + a sin(w t)``, ``y = y_c + (a / 2) sin(2 w t)``, ``z = z``. Gerono's curve is
    used (rather than Bernoulli's) because it has a simple trigonometric parametrisation
    whose speed never vanishes: ``x' = a w cos(w t)`` and ``y' = a w cos(2 w t)`` are never
    zero together.

    The tangent direction never points along ``-sign(a w) y`` (that needs ``cos(w t) = 0``
    with ``cos(2 w t) = +1``), so psi_r is taken continuously on the branch
    ``(beta - 2 pi, beta)`` with ``beta = sign(a w) pi / 2``; the figure eight has turning
    number zero, so this psi_r is periodic and bounded.
    """

    a: float
    """Half-width along x [m], > 0."""
    omega: float
    """Rate [rad/s], nonzero; period 2 pi / |omega|."""
    center: tuple[float, ...] = (0.0, 0.0)
    """Centre (x_c, y_c) [m], or (x_c, y_c, z) [m] giving the depth as well."""
    z: float | None = None
    """Constant depth [m]; from a 3-value ``center`` when omitted, else 0."""
    _depth: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _finite("lemniscate.a", self.a, positive=True))
        object.__setattr__(self, "omega", _finite("lemniscate.omega", self.omega, nonzero=True))
        size = np.asarray(self.center).shape
        if size not in ((2,), (3,)):
            raise ValueError(f"lemniscate.center: expected [x, y] or [x, y, z], got shape {size}")
        centre = _vector("lemniscate.center", self.center, size[0])
        if len(centre) == 3:
            if self.z is not None and float(self.z) != centre[2]:
                raise ValueError(
                    f"lemniscate.z: {self.z} contradicts the depth {centre[2]} in center; "
                    "give the depth once"
                )
            depth = centre[2]
        else:
            depth = 0.0 if self.z is None else _finite("lemniscate.z", self.z)
        object.__setattr__(self, "center", centre[:2])
        object.__setattr__(self, "z", depth)
        object.__setattr__(self, "_depth", depth)

    def _path(self, t: FloatArray) -> PathSample:
        a, w = self.a, self.omega
        ph = w * t
        s1, c1 = np.sin(ph), np.cos(ph)
        s2, c2 = np.sin(2.0 * ph), np.cos(2.0 * ph)
        n = t.shape[0]
        p = np.empty((n, 3))
        d1 = np.zeros((n, 3))
        d2 = np.zeros((n, 3))
        d3 = np.zeros((n, 3))
        p[:, 0] = self.center[0] + a * s1
        p[:, 1] = self.center[1] + 0.5 * a * s2
        p[:, 2] = self._depth
        d1[:, 0] = a * w * c1
        d1[:, 1] = a * w * c2
        d2[:, 0] = -a * w**2 * s1
        d2[:, 1] = -2.0 * a * w**2 * s2
        d3[:, 0] = -a * w**3 * c1
        d3[:, 1] = -4.0 * a * w**3 * c2
        beta = math.copysign(0.5 * math.pi, w)
        raw = np.arctan2(d1[:, 1], d1[:, 0])
        psi = beta - 2.0 * math.pi + np.mod(raw - beta, 2.0 * math.pi)
        return p, d1, d2, d3, psi


def _smoothstep(x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Quintic smoothstep s(x) = 10x^3 - 15x^4 + 6x^5, its integral S and s', s''.

    s(0) = 0, s(1) = 1, s' and s'' vanish at both ends, and S(1) = 1/2.
    """
    x2 = x * x
    x3 = x2 * x
    s_int = x3 * x3 - 3.0 * x3 * x2 + 2.5 * x2 * x2
    s = 10.0 * x3 - 15.0 * x2 * x2 + 6.0 * x3 * x2
    s1 = 30.0 * x2 * (1.0 - x) ** 2
    s2 = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
    return s_int, s, s1, s2


@dataclass(frozen=True)
class Waypoints(_TangentReference):
    """Piecewise-linear path through waypoints at constant speed, with blended corners.

    Along each segment the leader moves at ``speed``. At an interior waypoint where the
    direction turns by ``phi``, the corner is cut between the two tangent points a circular
    arc of radius ``corner_radius`` would use (at ``corner_radius tan(phi / 2)`` before and
    after the waypoint). Between them the velocity goes from the incoming to the outgoing
    segment velocity through a quintic smoothstep ``v = v_in + (v_out - v_in) s(tau / T)``
    with ``T = 2 corner_radius tan(phi / 2) / speed``, which lands exactly on the outgoing
    tangent point. The speed dips to ``speed cos(phi / 2)`` mid-corner.

    Continuity: the position is C3 and the velocity direction C2, so ``eta_r`` (attitude
    included) is C2: ``eta_r``, ``eta_r_dot`` and ``eta_r_ddot`` are all continuous.
    Before t = 0 and after the last waypoint the path continues straight along the first
    and last segments, so the reference is defined for every t (prediction horizons run
    past the end).
    """

    points: tuple[tuple[float, float, float], ...]
    """Waypoints (K, 3) [m], K >= 2, consecutive ones distinct; the path starts at the first."""
    speed: float
    """Speed along the segments [m/s], > 0."""
    corner_radius: float
    """Radius of the equivalent corner arc [m], > 0 (sets where the blends start and end)."""
    _tables: dict[str, FloatArray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
            raise ValueError(
                f"waypoints.points: expected at least 2 points of [x, y, z], got shape {pts.shape}"
            )
        if not np.all(np.isfinite(pts)):
            raise ValueError("waypoints.points: every coordinate must be finite")
        speed = _finite("waypoints.speed", self.speed, positive=True)
        radius = _finite("waypoints.corner_radius", self.corner_radius, positive=True)
        object.__setattr__(self, "points", tuple(tuple(float(c) for c in p) for p in pts))
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "corner_radius", radius)
        object.__setattr__(self, "_tables", _waypoint_tables(pts, speed, radius))

    def _path(self, t: FloatArray) -> PathSample:
        tab = self._tables
        last = tab["t_start"].shape[0] - 1
        idx = np.clip(np.searchsorted(tab["t_start"], t, side="right") - 1, 0, last)
        tau = t - tab["t_start"][idx]
        dur = tab["duration"][idx]
        # Straight pieces have dv = 0, so only the blends depend on x.
        x = np.clip(tau / dur, 0.0, 1.0)
        s_int, s, s1, s2 = _smoothstep(x)
        v_in = tab["v_in"][idx]
        dv = tab["dv"][idx]
        p = tab["start"][idx] + v_in * tau[:, None] + dv * (dur * s_int)[:, None]
        d1 = v_in + dv * s[:, None]
        d2 = dv * (s1 / dur)[:, None]
        d3 = dv * (s2 / dur**2)[:, None]
        heading = np.arctan2(d1[:, 1], d1[:, 0])
        psi = tab["psi_start"][idx] + _wrap_to_pi(heading - tab["heading_start"][idx])
        return p, d1, d2, d3, psi


def _waypoint_tables(pts: FloatArray, speed: float, radius: float) -> dict[str, FloatArray]:
    """Piece tables of :class:`Waypoints`: alternating straight pieces and corner blends.

    Each piece stores its start time, start point, incoming velocity, velocity change
    (zero on straight pieces), duration (1 on straight pieces, where it is unused), the
    raw heading of its first tangent and psi_r there (unwrapped). psi_r is unwrapped piece
    by piece: within a piece the horizontal velocity stays in a cone narrower than pi (a
    convex combination of two non-opposite vectors), so the heading change from the piece
    start is the wrapped difference.
    """
    seg = np.diff(pts, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    for k, length in enumerate(lengths):
        if length < 1e-9:
            raise ValueError(
                f"waypoints.points: waypoints {k} and {k + 1} coincide ({pts[k].tolist()}); "
                "consecutive waypoints must be distinct"
            )
    dirs = seg / lengths[:, None]
    for k, d in enumerate(dirs):
        if math.hypot(d[0], d[1]) < _VERTICAL_TOLERANCE:
            raise ValueError(
                f"waypoints.points: segment {k} -> {k + 1} is vertical; psi_r = atan2(y', x') "
                "needs a horizontal component"
            )
    n_corner = dirs.shape[0] - 1
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", dirs[:-1], dirs[1:]), -1.0, 1.0))
    for k in range(n_corner):
        if turn[k] > math.pi - 1e-6:
            raise ValueError(
                f"waypoints.points: the path reverses at waypoint {k + 1} ({pts[k + 1].tolist()}); "
                "a reversal cannot be blended"
            )
    tangent = radius * np.tan(0.5 * turn)
    tangent[turn < 1e-12] = 0.0
    # Tangent lengths claimed at the start and at the end of each segment.
    at_start = np.concatenate(([0.0], tangent))
    at_end = np.concatenate((tangent, [0.0]))
    need = at_start + at_end
    if np.any(need > lengths * (1.0 + 1e-12)):
        k = int(np.argmax(need / lengths))
        per_radius = need / radius
        safe = per_radius > 0
        r_max = float(np.min(lengths[safe] / per_radius[safe]))
        raise ValueError(
            f"waypoints.corner_radius: {radius} m is too large for segment {k} -> {k + 1} "
            f"(length {lengths[k]:.6g} m, its corners need {need[k]:.6g} m); "
            f"expected at most {r_max:.6g} m"
        )
    vel = dirs * speed
    t_start: list[float] = []
    start: list[FloatArray] = []
    v_in: list[FloatArray] = []
    dv: list[FloatArray] = []
    duration: list[float] = []
    t = 0.0
    for k in range(dirs.shape[0]):
        line_len = max(lengths[k] - need[k], 0.0)
        t_start.append(t)
        start.append(pts[k] + dirs[k] * at_start[k])
        v_in.append(vel[k])
        dv.append(np.zeros(3))
        duration.append(1.0)
        t += line_len / speed
        if k < n_corner and tangent[k] > 0:
            vh_in, vh_out = vel[k, :2], vel[k + 1, :2]
            diff = vh_out - vh_in
            s_min = float(np.clip(-(vh_in @ diff) / max(diff @ diff, 1e-300), 0.0, 1.0))
            if np.linalg.norm(vh_in + s_min * diff) < _VERTICAL_TOLERANCE * speed:
                raise ValueError(
                    f"waypoints.points: the corner at waypoint {k + 1} turns through the "
                    "vertical; psi_r = atan2(y', x') needs a horizontal component"
                )
            t_start.append(t)
            start.append(pts[k + 1] - dirs[k] * tangent[k])
            v_in.append(vel[k])
            dv.append(vel[k + 1] - vel[k])
            blend = 2.0 * tangent[k] / speed
            duration.append(blend)
            t += blend
    v_in_arr = np.array(v_in)
    dv_arr = np.array(dv)
    duration_arr = np.array(duration)
    heading_start = np.arctan2(v_in_arr[:, 1], v_in_arr[:, 0])
    v_out = v_in_arr + dv_arr
    heading_end = np.arctan2(v_out[:, 1], v_out[:, 0])
    psi_start = np.empty(len(t_start))
    psi_start[0] = heading_start[0]
    for j in range(1, len(t_start)):
        psi_end_prev = psi_start[j - 1] + _wrap_to_pi(heading_end[j - 1] - heading_start[j - 1])
        psi_start[j] = psi_end_prev + _wrap_to_pi(heading_start[j] - heading_end[j - 1])
    return {
        "t_start": np.array(t_start),
        "start": np.array(start),
        "v_in": v_in_arr,
        "dv": dv_arr,
        "duration": duration_arr,
        "heading_start": heading_start,
        "psi_start": psi_start,
    }


_KINDS: dict[str, Callable[..., _TangentReference]] = {
    "helix": Helix,
    "line": Line,
    "lemniscate": Lemniscate,
    "waypoints": Waypoints,
}


def make_reference(kind: str, **params: Any) -> Reference:
    """Build a reference trajectory by name.

    Parameters
    ----------
    kind : {'helix', 'line', 'lemniscate', 'waypoints'}
        Which class; ``'helix'`` with no parameters is eq. (66).
    **params
        Keyword arguments of that class.

    Returns
    -------
    Reference
    """
    try:
        cls = _KINDS[kind]
    except KeyError:
        raise ValueError(
            f"reference.kind: unknown kind {kind!r}; expected one of {sorted(_KINDS)}"
        ) from None
    try:
        return cls(**params)
    except TypeError as exc:
        raise ValueError(f"reference.{kind}: invalid parameters {sorted(params)}: {exc}") from None
