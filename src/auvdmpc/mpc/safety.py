"""The safety layer of collision avoidance: uncertainty radii, robust rows, a backup plan.

docs/safety.md derives every quantity here; docs/decisions.md "Safety" records the choices.
In short, vehicle i at period k holds a plan of neighbour j with stamp s, age a = k - s
(periods, from the stamp the message carries: delays and losses only raise it). It keeps

    n^T (p_i(k+l) - y_hat_j(k+l)) >= R_j(a, l),  n = unit(pbar_i - y_hat_j)        (robust row)

at every lead l where the nominal plans come close (the half-plane tangent to the sphere of
radius R around y_hat_j, a sufficient condition for ||p_i - y_hat_j|| >= R). Each vehicle
takes full responsibility against the other's uncertain position, so the rows hold whatever
the neighbour does within its bounds; nothing assumes that both sides saw the same data.
The radius collects, in metres,

* ``r_s``: the distance the real vehicles must keep (eq. (26));
* ``2 eps``: the tube, the largest distance between a real path and its own plan within a
  period (both vehicles; :attr:`SafetyParameters.tube`);
* ``b_j``: the sender's declared position bound (``Message.position_bound``);
* ``rho_j(a, l)``: how far j's current plan may be from the one received,
  :meth:`UncertaintyModel.plan_radius` (reachable set of j's bounds, or its commitment);
* the inter-sample margin: the planned relative path is straight between samples and moves
  at most ``L = 2 V Ts``; a straight segment whose ends lie outside a sphere of radius
  ``sqrt(r^2 + L^2 / 4)`` stays outside the sphere of radius r (a chord argument).

Layer 1: numpy, numba and the vehicle model only (docs/architecture.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple, TypeVar, overload

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvdmpc.log_codes import SafetyAction
from auvdmpc.mpc.settings import CollisionSettings

FloatArray = NDArray[np.float64]
_T = TypeVar("_T")

#: Ages above this are extended by the worst growth per period (not tabulated).
MAX_TABULATED_AGE = 64

#: The stamp of every vehicle's first plan: made before any message and any previous plan
#: (collision-blind, with the frozen J), so its successor is not committed to it (A4) and
#: receivers give it the reachable radius (docs/safety.md "Cold start").
COLD_STAMP = 0

#: The stamp of every vehicle's launch pose, "broadcast" before the first solve: known to
#: every vehicle before the dive (never lost or delayed), nobody committed to it, so
#: receivers give it the reachable radius like a first plan (docs/safety.md "Cold start").
START_STAMP = -1


@overload
def uncommitted(stamp: int) -> bool: ...
@overload
def uncommitted(stamp: NDArray[np.int64]) -> NDArray[np.bool_]: ...
def uncommitted(stamp: int | NDArray[np.int64]) -> bool | NDArray[np.bool_]:
    """Whether nobody committed to the plan of this stamp (or of each stamp): a first plan
    (:data:`COLD_STAMP`) or a launch pose (:data:`START_STAMP`); its receivers give it the
    reachable radius (docs/safety.md "Cold start", "Launch poses")."""
    return stamp <= COLD_STAMP


class MotionBounds(NamedTuple):
    """What every vehicle knows of another's outer-loop bounds (eqs. (24)-(25))."""

    Ts: float
    du_min: FloatArray
    du_max: FloatArray
    u_min: FloatArray
    u_max: FloatArray
    pitch_max: float
    """|theta| the vehicles stay below [rad] (psi rate = r / cos theta, eq. (3))."""

    @property
    def speed(self) -> float:
        """V: the largest planned speed ||(u, v, w)|| the amplitude bounds allow [m/s]."""
        top = np.maximum(np.abs(self.u_min[:3]), np.abs(self.u_max[:3]))
        return float(np.linalg.norm(top))


def motion_bounds(
    Ts: float,
    du_min: ArrayLike,
    du_max: ArrayLike,
    u_min: ArrayLike,
    u_max: ArrayLike,
    pitch_max: float,
) -> MotionBounds:
    """:class:`MotionBounds` from 5-vectors (copied, read-only)."""
    vecs = []
    for name, value in (("du_min", du_min), ("du_max", du_max), ("u_min", u_min), ("u_max", u_max)):
        arr = np.array(value, dtype=float)
        if arr.shape != (5,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: expected 5 finite values, got {value!r}")
        arr.flags.writeable = False
        vecs.append(arr)
    if not 0.0 <= pitch_max < math.pi / 2:
        raise ValueError(f"pitch_max: expected a value in [0, pi/2), got {pitch_max!r}")
    if not Ts > 0:
        raise ValueError(f"Ts: expected a value > 0, got {Ts!r}")
    return MotionBounds(float(Ts), vecs[0], vecs[1], vecs[2], vecs[3], float(pitch_max))


class SafetyParameters(NamedTuple):
    """The assumptions the guarantee rests on (docs/safety.md "Assumptions")."""

    r_s: float
    """Distance the real vehicles keep [m]."""
    tube: float
    """eps: largest distance between a real path and the straight plan segment of its
    period, own and any neighbour's [m] (measured: docs/safety.md "Tube")."""
    anchor: float
    """eps_1 <= eps: largest distance between a vehicle's position at k and its plan's
    y(k|k-1) (each new plan restarts from the measured pose) [m]."""
    heading_anchor: float
    """Largest |psi(k) - psi(k|k-1)| + |theta(k) - theta(k|k-1)| [rad]."""
    commitment: float
    """delta: the box every vehicle keeps its new plan in at lead l, around its previous
    plan translated by the re-anchoring, has half-width delta l; 0: no commitment [m]."""
    guarantee_leads: int
    """Leads whose rows carry the full radius R(a, l); rows further ahead use R(a, G) (the
    radius a row will need when it becomes a guarantee row with data of the same age)."""


def _step_bounds(b: MotionBounds, n: int) -> FloatArray:
    """|v_new(s+m) - v_old(s+m|s)| per input, row m = 0..n-1: both sequences start from
    v(s-1) and share the applied first move v(s) (so m = 0 gives 0), then move by at most
    the increment range per step inside the amplitude range."""
    return np.minimum(np.arange(n)[:, None] * (b.du_max - b.du_min), b.u_max - b.u_min)


def reach_steps(
    b: MotionBounds, n: int, plan_length: int, a: int, heading_anchor: float
) -> FloatArray:
    """Per-sample growth ``g[m]`` (m = 0..n-1) of the reachable radius (docs/safety.md).

    ``rho_reach(M) = Ts * sum_{m<M} g[m]`` bounds ||y_new(s+M) - y_old(s+M|s)|| for two
    velocity sequences within the bounds with the same start, integrated by the outer model
    ``y(m+1) = y(m) + Ts J(theta(m), psi(m)) v(m)`` (eq. (19)) with the attitude integrated
    along each sequence. ``||J1 w1 - J2 w2|| <= ||w1 - w2|| + ||J1 - J2|| ||w2||`` and
    ``||Rz(psi1) Ry(theta1) - Rz(psi2) Ry(theta2)|| <= |dpsi| + |dtheta|``; the attitude
    difference grows with the q, r differences (psi rate r / cos theta, |theta| <=
    pitch_max) and by ``heading_anchor`` at each of the first ``a`` re-anchorings. Past the
    old plan's last sample (m >= plan_length) the old plan is an extrapolation: g = 2 V.
    """
    V = b.speed
    c = math.cos(b.pitch_max)
    dsec = math.sin(b.pitch_max) / (c * c)
    r_max = float(max(abs(b.u_min[4]), abs(b.u_max[4])))
    g = np.empty(n)
    steps = _step_bounds(b, min(n, plan_length))
    dth = 0.0
    dps = 0.0
    for m in range(n):
        if m >= plan_length:
            g[m] = 2.0 * V
        else:
            D = steps[m]
            anchored = min(m, a) * heading_anchor
            rot = min(dth + dps + anchored, 2.0)
            d = D[:3]  # ||d|| as np.linalg.norm computes it (sqrt of the dot), without its checks
            g[m] = min(math.sqrt(d.dot(d)) + rot * V, 2.0 * V)
            dps += b.Ts * (D[4] / c + r_max * dsec * (dth + anchored))
            dth += b.Ts * D[3]
    return g


#: Tables already built, by their inputs: every vehicle of a fleet has the same bounds and
#: assumptions (A2), and so has every run of a sweep, so each table is built once per
#: process (BENCHMARKS.md "Safety layer"). Equal keys give equal tables bit for bit.
_RHO_TABLES: dict[tuple[object, ...], FloatArray] = {}
_GROWTH_TABLES: dict[tuple[object, ...], tuple[FloatArray, ...]] = {}
#: Entries a table cache keeps (it is emptied when full: runs of one process share a few).
_TABLE_CACHE_SIZE = 32


def _bounds_key(b: MotionBounds) -> bytes:
    """The bounds' exact bits (a dictionary key)."""
    scalars = np.array([b.Ts, b.pitch_max])
    return b"".join(v.tobytes() for v in (scalars, b.du_min, b.du_max, b.u_min, b.u_max))


def _remember(cache: dict[tuple[object, ...], _T], key: tuple[object, ...], value: _T) -> _T:
    if len(cache) >= _TABLE_CACHE_SIZE:
        cache.clear()
    cache[key] = value
    return value


def _growth_table(b: MotionBounds, horizon: int, heading_anchor: float) -> tuple[FloatArray, ...]:
    """:func:`reach_steps` of the longest chain of every age a = 0..MAX_TABULATED_AGE
    (a + Np + 1 samples, read-only): shorter chains are its prefixes (g[m] does not depend
    on the length asked for), so one pass per age serves every lead. The committed and
    the reachable model of a layer share it (the commitment does not enter g)."""
    key = (_bounds_key(b), horizon, heading_anchor)
    table = _GROWTH_TABLES.get(key)
    if table is not None:
        return table
    rows = []
    for a in range(MAX_TABULATED_AGE + 1):
        g = reach_steps(b, a + horizon + 1, horizon, a, heading_anchor)
        g.flags.writeable = False
        rows.append(g)
    return _remember(_GROWTH_TABLES, key, tuple(rows))


class UncertaintyModel:
    """Radii of the robust rows, tabulated by age a and lead l (docs/safety.md).

    Parameters
    ----------
    bounds
        The neighbours' outer-loop bounds (a fleet shares them).
    params
        The assumptions (tube, commitment, ...).
    horizon
        Np, the length of every plan.
    """

    def __init__(self, bounds: MotionBounds, params: SafetyParameters, horizon: int) -> None:
        if horizon < 1:
            raise ValueError(f"horizon: expected an integer >= 1, got {horizon}")
        if params.guarantee_leads < 1:
            raise ValueError(
                f"guarantee_leads: expected an integer >= 1, got {params.guarantee_leads}"
            )
        for name in ("r_s", "tube", "anchor", "heading_anchor", "commitment"):
            value = getattr(params, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: expected a finite value >= 0, got {value!r}")
        if params.anchor > params.tube:
            raise ValueError(
                f"anchor: expected <= tube ({params.tube}) (y(k|k-1) is a sample of the "
                f"plan segment), got {params.anchor}"
            )
        self.bounds = bounds
        self.params = params
        self.horizon = horizon
        self.chord = bounds.speed * bounds.Ts
        """L / 2 = V Ts: half the largest relative motion of a pair within one period."""
        self.commitment_slope = (
            params.commitment + params.heading_anchor * self.chord if params.commitment > 0 else 0.0
        )
        """Half-width per lead of the commitment box (A4) [m]: delta plus what the attitude
        re-anchoring (<= ``heading_anchor``) moves a plan replayed from the measured pose,
        ``heading_anchor V Ts`` per sample (||J1 - J2|| <= |dpsi| + |dtheta|), so that the
        previous plan's moves, replayed, keep the box (docs/safety.md A4)."""
        key = (_bounds_key(bounds), params, horizon)
        table = _RHO_TABLES.get(key)
        if table is None:
            table = _remember(_RHO_TABLES, key, self._radius_table())
        self._rho = table
        self.growth = 2.0 * bounds.speed * bounds.Ts + params.anchor
        """Largest growth of rho per period of age (the reach cap plus one re-anchoring)."""

    def _radius_table(self) -> FloatArray:
        """rho(a, l) for a = 0..MAX_TABULATED_AGE, l = 0..Np + 1 (the chord needs the next
        lead's radius), read-only."""
        table = np.empty((MAX_TABULATED_AGE + 1, self.horizon + 2))
        for a, g in enumerate(_growth_table(self.bounds, self.horizon, self.params.heading_anchor)):
            for l in range(self.horizon + 2):
                table[a, l] = self._plan_radius(a, l, g)
        table.flags.writeable = False
        return table

    def _plan_radius(self, a: int, l: int, g: FloatArray) -> float:
        """rho(a, l); ``g``: :func:`reach_steps` of age a, at least a + l samples long."""
        p = self.params
        b = self.bounds
        if a == 0:  # the sender's plan of this period is known exactly
            return 0.0
        M = a + l
        reach = b.Ts * float(g[:M].sum()) + a * p.anchor
        if p.commitment <= 0.0:
            return reach
        # chain of a commitments (plans s+1..k): link m bounds plan s+m against s+m-1 at
        # sample k+l, the newer plan's lead j = a + l - m, committed for 1 <= j <= Np - 1;
        # each link is the box (sqrt(3) delta) plus that plan's re-anchoring (eps_1). The
        # attitude re-anchoring needs no term: the rows bound positions, whatever the heading.
        if l < 1 or a + l > self.horizon:
            return reach
        # link m: the newer plan's lead j = a + l - m, box half-width delta j per axis
        leads = a * (2 * l + a - 1) // 2  # sum of j over l..a+l-1
        return min(reach, a * p.anchor + math.sqrt(3.0) * self.commitment_slope * leads)

    def plan_radius(self, a: int, l: int) -> float:
        """rho(a, l): how far the sender's current plan may be from the received one at the
        received plan's sample shifted to lead l (a = 0: the plan of this period, 0).

        The smaller of the reachable bound (:func:`reach_steps`, plus one re-anchoring per
        period of age) and, with a commitment, the chain of a commitments. Ages above
        :data:`MAX_TABULATED_AGE` grow by :attr:`growth` per period (never smaller).
        """
        if a < 0 or l < 0:
            raise ValueError(f"a, l: expected values >= 0, got {a}, {l}")
        l = min(l, self.horizon + 1)
        if a > MAX_TABULATED_AGE:
            return float(self._rho[-1, l]) + (a - MAX_TABULATED_AGE) * self.growth
        return float(self._rho[a, l])

    def row_radius(self, a: int, l: int, position_bound: float = 0.0) -> float:
        """R(a, l): the radius the robust row at lead l keeps around the received plan.

        ``sqrt((r_s + 2 eps + b + rho(a, l'+1))^2 + (V Ts)^2)`` with ``l' = min(l, G)``:
        the radius of the segment after sample l (rho grows with the lead), widened by
        the chord margin, so both segments next to the sample are covered.
        """
        p = self.params
        lead = min(l, p.guarantee_leads) + 1
        inner = p.r_s + 2.0 * p.tube + position_bound + self.plan_radius(a, lead)
        return math.sqrt(inner * inner + self.chord * self.chord)

    def row_radii(self, a: int, n: int, position_bound: float = 0.0) -> FloatArray:
        """R(a, l) for l = 1..n (a new array)."""
        return np.array([self.row_radius(a, l, position_bound) for l in range(1, n + 1)])


#: Slack [m] of :meth:`SafetyLayer.reach` over the largest row radius plus the lookahead:
#: far above the rounding of either, so a plan left out by it never had a row.
REACH_MARGIN = 1e-6


@njit(cache=True)
def plans_apart(own: FloatArray, other: FloatArray, reach: float) -> bool:
    """Whether two plans of the same stamp stay farther than ``reach`` apart (positions)
    at every sample the rows of a plan one period old compare: both shifted by one and
    held, lead l compares sample min(l + 1, n - 1) of each (docs/safety.md "Who enters
    the QP"). False for plans of different shapes or with non-finite positions."""
    n = own.shape[0]
    if other.shape[0] != n or own.shape[1] < 3 or other.shape[1] < 3:
        return False
    r2 = reach * reach
    for m in range(min(1, n - 1), n):
        d2 = 0.0
        for c in range(3):
            d = own[m, c] - other[m, c]
            d2 += d * d
        if not d2 > r2:  # NaN: not apart
            return False
    return True


@njit(cache=True)
def robust_rows_kernel(
    own: FloatArray,
    others: FloatArray,
    radii: FloatArray,
    lookahead: float,
    free: FloatArray,
    gamma: FloatArray,
    A: FloatArray,
    lower: FloatArray,
    slack_of_row: NDArray[np.int64],
) -> int:
    """Robust rows ``A z >= lower`` into ``A``, ``lower``; returns their number.

    Row (o, l) is ``n^T (free[l] + gamma[l] z - others[o, l]) >= radii[o, l]`` with
    ``n = unit(own[l] - others[o, l])``, imposed where the nominal distance is below
    ``radii[o, l] + lookahead`` (``lookahead = r_d - r_s``: rows appear as early as the
    nominal rows of eqs. (26)-(28) do). Coincident nominal positions take n = x.
    ``slack_of_row`` receives, for every row, the index of its plan among the plans with
    rows (0, 1, ...): one slack per neighbour (docs/safety.md "When the rows cannot hold").
    """
    n_o, Np, _ = others.shape
    n_z = gamma.shape[2]
    count = 0
    group = 0
    for o in range(n_o):
        first = count
        for l in range(Np):
            d0 = own[l, 0] - others[o, l, 0]
            d1 = own[l, 1] - others[o, l, 1]
            d2 = own[l, 2] - others[o, l, 2]
            dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if dist >= radii[o, l] + lookahead:
                continue
            if dist < 1e-9:
                n0, n1, n2 = 1.0, 0.0, 0.0
            else:
                n0, n1, n2 = d0 / dist, d1 / dist, d2 / dist
            for c in range(n_z):
                A[count, c] = n0 * gamma[l, 0, c] + n1 * gamma[l, 1, c] + n2 * gamma[l, 2, c]
            lower[count] = (
                radii[o, l]
                + n0 * (others[o, l, 0] - free[l, 0])
                + n1 * (others[o, l, 1] - free[l, 1])
                + n2 * (others[o, l, 2] - free[l, 2])
            )
            slack_of_row[count] = group
            count += 1
        group += count > first
    return count


def clearance(plan: FloatArray, others: FloatArray, radii: FloatArray, lookahead: float) -> float:
    """min over the rows' samples of ||plan[l] - others[o, l]|| - radii[o, l] (inf: none).

    ``plan`` (Np, >= 3), ``others`` (n_o, Np, 3), ``radii`` (n_o, Np); samples farther than
    ``radii + lookahead`` carry no row and are skipped, as in :func:`robust_rows_kernel`.
    """
    if others.shape[0] == 0:
        return math.inf
    gap = np.linalg.norm(plan[None, :, :3] - others, axis=2) - radii
    near = gap < lookahead
    return float(gap[near].min()) if near.any() else math.inf


@njit(cache=True)
def brake_plan(
    eta: FloatArray,
    v_prev: FloatArray,
    du_min: FloatArray,
    du_max: FloatArray,
    u_min: FloatArray,
    u_max: FloatArray,
    Ts: float,
    v_plan: FloatArray,
    y_plan: FloatArray,
) -> None:
    """The braking backup: every velocity goes to 0 as fast as the increment bounds allow.

    ``v_plan[m]`` (m = 0..Np-1) moves ``v(m-1)`` towards 0 by at most the increment bound
    and is clipped into the amplitude bounds; ``y_plan[m]`` = y(k+m+1) of the outer model
    (19), ``y(m+1) = y(m) + Ts J(y(m)) v(m)`` from y(0) = eta. Whenever ``v_prev`` satisfies
    (24), every move satisfies (24)-(25) (0 lies in both intervals), so the plan is always
    feasible; it ends at rest, the smallest set of places the vehicle can be in.
    """
    Np = v_plan.shape[0]
    v = v_prev.copy()
    pose = eta.copy()
    for m in range(Np):
        for p in range(5):
            step = min(max(-v[p], du_min[p]), du_max[p])
            v[p] = min(max(v[p] + step, u_min[p]), u_max[p])
            v_plan[m, p] = v[p]
        th = pose[3]
        ps = pose[4]
        cth, sth, cps, sps = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
        pose[0] += Ts * (cps * cth * v[0] - sps * v[1] + cps * sth * v[2])
        pose[1] += Ts * (sps * cth * v[0] + cps * v[1] + sps * sth * v[2])
        pose[2] += Ts * (-sth * v[0] + cth * v[2])
        pose[3] += Ts * v[3]
        pose[4] += Ts * v[4] / cth
        for c in range(5):
            y_plan[m, c] = pose[c]


@dataclass(frozen=True)
class BackupChoice:
    """The outcome of :func:`choose_backup` for one period."""

    action: SafetyAction
    qp_clearance: float
    """Clearance of the QP's plan (:func:`clearance`) [m]."""
    brake_clearance: float
    """Clearance of the braking plan (NaN when it was not needed) [m]."""


def choose_backup(
    slack: float,
    tolerance: float,
    qp_plan: FloatArray,
    brake_positions: FloatArray | None,
    others: FloatArray,
    radii: FloatArray,
    lookahead: float,
) -> BackupChoice:
    """Keep the QP plan while its rows hold; else the safer of it and the braking plan.

    The rows hold when the QP's slack is at most ``tolerance``. Otherwise both plans are
    measured by the same exact clearance (not the linearised rows), and braking is chosen
    only when it is strictly safer.
    """
    if not slack > tolerance:
        return BackupChoice(SafetyAction.NONE, math.nan, math.nan)
    qp = clearance(qp_plan, others, radii, lookahead)
    if brake_positions is None:
        return BackupChoice(SafetyAction.BEST_EFFORT, qp, math.nan)
    brake = clearance(brake_positions, others, radii, lookahead)
    action = SafetyAction.BRAKE if brake > qp else SafetyAction.BEST_EFFORT
    return BackupChoice(action, qp, brake)


class SafetyLayer:
    """The safety layer of one vehicle: radii of its rows, its tube check and its backup.

    Parameters
    ----------
    model
        The radii (the fleet's bounds and the assumptions).
    lookahead
        r_d - r_s: rows appear this far outside their radius.
    tolerance
        Collision slack [m] above which the rows did not hold (the backup decides).
    """

    def __init__(self, model: UncertaintyModel, lookahead: float, tolerance: float) -> None:
        if not (math.isfinite(lookahead) and lookahead >= 0):
            raise ValueError(f"lookahead: expected a finite value >= 0, got {lookahead!r}")
        if not (math.isfinite(tolerance) and tolerance >= 0):
            raise ValueError(f"tolerance: expected a finite value >= 0, got {tolerance!r}")
        self.model = model
        self.lookahead = lookahead
        self.tolerance = tolerance
        free = model.params._replace(commitment=0.0)
        self.reach_model = (
            model
            if model.params.commitment <= 0.0
            else UncertaintyModel(model.bounds, free, model.horizon)
        )
        """The radii of plans nobody committed to (a sender's first plan, COLD_STAMP)."""
        self._inner = self._inner_table(model)
        self._inner_reach = self._inner_table(self.reach_model)
        self._chord2 = model.chord * model.chord
        self._widest: list[float] = self._inner_reach[:, -1].tolist()
        self._radii_cache: dict[tuple[bytes, ...], FloatArray] = {}
        self._widening_cache: dict[tuple[int, float], float] = {}
        b = model.bounds
        self._brake_args = (b.du_min, b.du_max, b.u_min, b.u_max, b.Ts)

    @staticmethod
    def _inner_table(model: UncertaintyModel) -> FloatArray:
        """r_s + 2 eps + rho(a, min(l, G) + 1) by age 0..MAX_TABULATED_AGE and lead 1..Np."""
        p = model.params
        leads = np.minimum(np.arange(1, model.horizon + 1), p.guarantee_leads) + 1
        # (r_s + 2 eps) + rho, as row_radius adds them; rho's table has every tabulated age
        table = p.r_s + 2.0 * p.tube + model._rho[:, np.minimum(leads, model.horizon + 1)]
        table.flags.writeable = False
        return table

    def radii_into(
        self,
        out: FloatArray,
        ages: NDArray[np.int64],
        position_bounds: FloatArray,
        cold: NDArray[np.bool_] | None = None,
    ) -> FloatArray:
        """R(a_o, l) + the declared bounds, row o per received plan, l = 1..Np, into ``out``;
        ``cold[o]``: plan o is its sender's first (no commitment: the reachable radius)."""
        n_o = ages.shape[0]
        key = (ages.tobytes(), position_bounds.tobytes(), b"" if cold is None else cold.tobytes())
        cached = self._radii_cache.get(key)
        if cached is not None:  # the same ages and bounds as a recent period
            out[:n_o] = cached
            return out[:n_o]
        if n_o and int(ages.min()) < 0:
            raise ValueError(f"ages: expected values >= 0, got {ages.tolist()}")
        radii = self._radii(out[:n_o], ages, position_bounds, cold)
        if len(self._radii_cache) >= 64:
            self._radii_cache.clear()
        self._radii_cache[key] = radii.copy()
        return radii

    def _radii(
        self,
        out: FloatArray,
        ages: NDArray[np.int64],
        position_bounds: FloatArray,
        cold: NDArray[np.bool_] | None,
        caps: FloatArray | None = None,
    ) -> FloatArray:
        """:func:`_radii_kernel` over this layer's tables into ``out`` (n_o, Np); ``caps``
        None: uncapped (:meth:`radii_into`), else :func:`capped_radii`'s caps."""
        p = self.model.params
        return _radii_kernel(
            self._inner, self._inner_reach, ages, position_bounds,
            np.zeros(ages.shape[0], dtype=np.bool_) if cold is None else cold,
            MAX_TABULATED_AGE, self.model.growth, p.r_s + 2.0 * p.tube, self._chord2,
            _NO_CAPS if caps is None else caps, caps is not None, out,
        )  # fmt: skip

    def widening(self, age: int, position_bound: float = 0.0) -> float:
        """How much farther than r_d a plan of this age must be searched for rows [m]: by
        its reachable radius, which also covers a first plan (COLD_STAMP; the search does
        not see stamps), never less than the committed one."""
        key = (age, position_bound)
        cached = self._widening_cache.get(key)
        if cached is not None:  # every period asks for the same few (age, bound) pairs
            return cached
        Np = self.model.horizon
        value = self.reach_model.row_radius(age, Np, position_bound) - self.model.params.r_s
        if len(self._widening_cache) >= 256:
            self._widening_cache.clear()
        self._widening_cache[key] = value
        return value

    def reach(self, age: int, position_bound: float = 0.0) -> float:
        """Distance [m] from the receiver's plan beyond which no sample of a plan of this
        age and declared bound gives a row: the largest R(a, l) (the reachable radius,
        never below the committed or capped one, at its widest lead) plus the lookahead
        and :data:`REACH_MARGIN` (docs/safety.md "Who enters the QP")."""
        top = MAX_TABULATED_AGE
        # the widest radius exactly as radii_into computes it: the first plan's (reachable)
        # table at its last lead (rho grows with the lead), plus the bound
        inner = self._widest[min(age, top)] + max(age - top, 0) * self.model.growth
        inner += position_bound
        return math.sqrt(inner * inner + self._chord2) + self.lookahead + REACH_MARGIN

    def backup(
        self,
        slack: float,
        eta: FloatArray,
        v_prev: FloatArray | None,
        qp_plan: FloatArray,
        others: FloatArray,
        radii: FloatArray,
        previous: FloatArray | None = None,
    ) -> tuple[BackupChoice, FloatArray | None, FloatArray | None]:
        """The period's safety action and, for :attr:`SafetyAction.BRAKE`, the braking
        velocity and output plans (None otherwise). ``v_prev`` None: no velocity plan
        (scheme c), best effort only. ``previous``: the own previous plan; under a
        commitment (A4) braking that leaves its box is still applied when it is safer, as
        :attr:`SafetyAction.BRAKE_UNCOMMITTED` (a breach of A4, counted): two vehicles
        whose rows fail at once and both keep their boxes cannot leave a collision course
        (docs/safety.md "When the rows cannot hold"; the broadcast box likewise,
        "Broadcast commitment")."""
        if not slack > self.tolerance:
            return BackupChoice(SafetyAction.NONE, math.nan, math.nan), None, None
        if v_prev is None:
            return (
                choose_backup(slack, self.tolerance, qp_plan, None, others, radii, self.lookahead),
                None,
                None,
            )
        Np = qp_plan.shape[0]
        v_plan = np.empty((Np, 5))
        y_plan = np.empty((Np, 5))
        brake_plan(eta, v_prev, *self._brake_args, v_plan, y_plan)
        choice = choose_backup(
            slack, self.tolerance, qp_plan, y_plan, others, radii, self.lookahead
        )
        if choice.action is not SafetyAction.BRAKE:
            return choice, None, None
        slope = self.model.commitment_slope
        if slope > 0.0 and previous is not None:
            if not commitment_kept(y_plan, previous, eta, slope):
                choice = replace(choice, action=SafetyAction.BRAKE_UNCOMMITTED)
        return choice, v_plan, y_plan


def commitment_rows(
    gamma: FloatArray,
    free: FloatArray,
    previous: FloatArray,
    eta: FloatArray,
    delta: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The commitment (A4) as hard rows ``lower <= C z <= upper`` (docs/safety.md).

    The new plan's position at lead l = 1..Np-1, ``free[l-1] + gamma[l-1] z``, stays within
    ``delta l`` per axis of the previous plan's ``previous[l]`` (the same sample) translated
    by the re-anchoring ``e = eta - previous[0]`` (plans may change more far ahead, where
    they are guesses; docs/safety.md). ``gamma`` (Np, n_y, n_z), ``free`` (Np,
    >= 3), ``previous`` (Np, >= 3): rows are ordered by sample, then x, y, z.
    """
    Np, _, n_z = gamma.shape
    e = eta[:3] - previous[0, :3]
    C = gamma[: Np - 1, :3, :].reshape(3 * (Np - 1), n_z)
    target = (previous[1:, :3] + e - free[: Np - 1, :3]).ravel()
    width = np.repeat(delta * np.arange(1, Np), 3)
    return np.ascontiguousarray(C), target - width, target + width


def safety_layer(
    Ts: float,
    du_min: ArrayLike,
    du_max: ArrayLike,
    u_min: ArrayLike,
    u_max: ArrayLike,
    horizon: int,
    collision: CollisionSettings,
) -> SafetyLayer:
    """The safety layer of a loop with these bounds and ``collision`` settings (robust form).

    The vehicle's own velocity bounds stand for every neighbour's (a fleet shares them, A2).
    """
    bounds = motion_bounds(Ts, du_min, du_max, u_min, u_max, collision.pitch_max)
    params = SafetyParameters(
        collision.r_s,
        collision.tube,
        collision.anchor,
        collision.heading_anchor,
        collision.commitment,
        collision.guarantee_leads,
    )
    model = UncertaintyModel(bounds, params, horizon)
    return SafetyLayer(model, collision.r_d - collision.r_s, collision.backup_tolerance)


def robust_rows(
    layer: SafetyLayer,
    own: FloatArray,
    others: FloatArray,
    ages: NDArray[np.int64] | None,
    position_bounds: FloatArray | None,
    free: FloatArray,
    gamma: FloatArray,
    A: FloatArray,
    lower: FloatArray,
    own_margin: float = 0.0,
    cold: NDArray[np.bool_] | None = None,
    caps: FloatArray | None = None,
    slack_of_row: NDArray[np.int64] | None = None,
) -> tuple[int, FloatArray]:
    """The robust rows of one solve into ``A``, ``lower`` (capacity n_o Np) and the radii.

    ``ages`` None: every plan is one period old (no faults); ``position_bounds`` None: 0.
    ``own_margin`` [m]: the receiver's own position bound (docs/navigation.md "Collision
    margins"); it adds to every sender's bound, as the two uncertainties add up. ``cold``
    (n_o,) bool, optional: plans that are their sender's first (the reachable radius).
    ``caps`` (n_o,) [m]: a second bound on each sender's plan (:func:`capped_radii`).
    ``slack_of_row`` (capacity n_o Np), optional: receives each row's slack, one per
    plan with rows (:func:`robust_rows_kernel`).
    Returns the number of rows and the radii (n_o, Np) (for the backup's clearance).
    """
    n_o, Np = others.shape[0], others.shape[1]
    if ages is None:
        ages = np.ones(n_o, dtype=np.int64)
    if position_bounds is None:
        position_bounds = np.zeros(n_o)
    if ages.shape != (n_o,) or position_bounds.shape != (n_o,):
        raise ValueError(
            f"ages, position_bounds: expected shape ({n_o},), got {ages.shape} and "
            f"{position_bounds.shape}"
        )
    if own_margin:
        position_bounds = position_bounds + own_margin
    if cold is not None and cold.shape != (n_o,):
        raise ValueError(f"cold: expected shape ({n_o},), got {cold.shape}")
    if caps is not None:
        radii = capped_radii(layer, ages, position_bounds, caps + own_margin, cold)
    else:
        radii = layer.radii_into(np.empty((n_o, Np)), ages, position_bounds, cold)
    if slack_of_row is None:
        slack_of_row = np.empty(n_o * Np, dtype=np.int64)
    count = robust_rows_kernel(
        own, others, radii, layer.lookahead, free, gamma, A, lower, slack_of_row
    )
    return count, radii


@njit(cache=True)
def anchor_error(eta: FloatArray, plan: FloatArray) -> float:
    """||eta[:3] - plan[0, :3]||: how far the vehicle is from its previous plan's y(k|k-1)
    (the tube check of A1, result.nc ``tube_error``). Compiled: inside the closed loop the
    numpy expression (a subtraction and a BLAS dot) cost 9-12 us per vehicle and period,
    this about 1 (BENCHMARKS.md "Safety layer"); the same sum of squares, bit for bit."""
    d0 = eta[0] - plan[0, 0]
    d1 = eta[1] - plan[0, 1]
    d2 = eta[2] - plan[0, 2]
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@njit(cache=True)
def commitment_kept(
    y_plan: FloatArray, previous: FloatArray, eta: FloatArray, delta: float
) -> bool:
    """Whether ``y_plan`` keeps A4 against ``previous``: ``|y_plan[l-1] - previous[l] - e|
    <= delta l (+ 1e-9)`` per axis for l = 1..Np-1, ``e = eta - previous[0]`` (positions)."""
    Np = y_plan.shape[0]
    for l in range(1, Np):
        width = delta * l + 1e-9
        for c in range(3):
            moved = y_plan[l - 1, c] - previous[l, c] - (eta[c] - previous[0, c])
            if abs(moved) > width:
                return False
    return True


# -- the broadcast commitment's radius (docs/safety.md "Broadcast commitment") ------------------


def capped_radii(
    layer: SafetyLayer,
    ages: NDArray[np.int64],
    position_bounds: FloatArray,
    caps: FloatArray,
    cold: NDArray[np.bool_] | None = None,
) -> FloatArray:
    """R(a_o, l) as :meth:`SafetyLayer.radii_into` (``cold`` as there), with rho + b_o
    capped at ``caps[o]``.

    ``caps[o]`` [m] is a second valid bound on the sender's plan (its broadcast commitment,
    :func:`broadcast_rho`, its declared bound included); inf: none. Returns (n_o, Np).
    Compiled (:func:`_radii_kernel`): every vehicle of an acoustic link asks for them in
    every period (BENCHMARKS.md "Acoustic link: the box widths computed once").
    """
    return layer._radii(
        np.empty((ages.shape[0], layer.model.horizon)), ages, position_bounds, cold, caps
    )


#: The caps of an uncapped :func:`_radii_kernel` call (never read).
_NO_CAPS = np.empty(0)


@njit(cache=True)
def _radii_kernel(
    inner: FloatArray,
    inner_reach: FloatArray,
    ages: NDArray[np.int64],
    position_bounds: FloatArray,
    cold: NDArray[np.bool_],
    top: int,
    growth: float,
    base: float,
    chord2: float,
    caps: FloatArray,
    capped: bool,
    out: FloatArray,
) -> FloatArray:
    """R(a_o, l) into ``out`` (n_o, Np), the one rule of :meth:`SafetyLayer.radii_into`
    and :func:`capped_radii`: the inner radius ``inner[a]`` (``inner_reach[a]`` for a cold
    plan) of an age ``a <= top``, widened by ``growth`` per period beyond it and by the
    declared bound; with ``capped`` its rho part (over ``base``) at most ``caps[o]``; then
    the chord. The operations in the order of the numpy expressions it replaced, bit for
    bit."""
    n_o, Np = ages.shape[0], inner.shape[1]
    for o in range(n_o):
        age = ages[o]
        at = min(age, top)
        extra = max(age - top, 0) * growth + position_bounds[o]
        table = inner_reach if cold[o] else inner
        for l in range(Np):
            if capped:
                radius = base + min(table[at, l] - base + extra, caps[o])
            else:
                radius = table[at, l] + extra
            out[o, l] = math.sqrt(radius * radius + chord2)
    return out
