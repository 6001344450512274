"""What crosses between vehicles: plan messages, the communication graph and proximity.

docs/decisions.md "Communication": each AUV broadcasts its predicted output sequence from its
last solve; at period k a vehicle uses its neighbours' sequences from period k-1, shifted
by one sample and padded with the last sample (Jacobi, one exchange per period). The
virtual leader "broadcasts" eta_r(k+1..k+Np) at period k (eq. (30)'s y_if term).

Two channels are modelled:

* the **communication graph** (eq. (30)'s neighbour terms): AUV i receives the plans of the
  AUVs j with a_ij > 0;
* the **proximity channel** used by collision avoidance (eqs. (26)-(28)): every vehicle
  whose plan may come within r_d of this one is heard (plans are exchanged anyway,
  docs/decisions.md "Outer loop"). Every plan's bounding sphere is computed once, when it
  arrives; up to 48 vehicles one compiled pass compares every pair of spheres (cheaper
  than building a tree), above that a k-d tree over the centres keeps the search
  O(N log N), not O(N^2). Without link faults two plans of the same period must also
  come within r_d at a common sample (what (26) compares).

Faults (docs/faults.md; :class:`LinkFaults`) are applied here, when a
message is delivered, never inside a controller: every directed link (receiver, sender),
the leader's included, loses messages independently or in bursts, every message is
delayed by a whole number of periods, and a link may go down for good. Without faults
every receiver holds the sender's newest broadcast (no per-link state, no random draw).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from auvdmpc.mpc.broadcast import BROADCAST_FIRST_LEAD
from auvdmpc.mpc.core import shift_and_hold
from auvdmpc.mpc.safety import START_STAMP

FloatArray = NDArray[np.float64]

#: Up to this many plans, every pair of bounding spheres is compared at once.
_BRUTE_FORCE_FLEET = 48
_NO_CANDIDATES: NDArray[np.intp] = np.empty(0, dtype=np.intp)
_NO_CANDIDATES.flags.writeable = False
IntArray = NDArray[np.int64]

#: ``Message.sender`` of the virtual leader's reference broadcast.
LEADER = -1

#: How a plan is continued past its last sample when it is shifted (see :func:`shift_plan`;
#: ``"mission"``: along the mission, :func:`shift_plan_along`).
Extrapolation = Literal["hold", "linear", "mission"]

#: Period index used for "never" (a link that never goes down).
NEVER = np.iinfo(np.int64).max


@dataclass(frozen=True)
class Message:
    """One broadcast plan.

    Attributes
    ----------
    sender
        0-based index of the sending AUV, or :data:`LEADER`.
    stamp
        Controller period k at which the plan was computed.
    y_plan
        Predicted outputs y(k+l|k), l = 1..Np, shape (Np, 5) (eq. (23)); read-only.
    active
        False when the sender's actuators have stopped: ``y_plan`` is then its sensed pose
        held constant, for collision avoidance only (a receiver drops it from its
        formation cost, eq. (30)).
    position_bound
        Metres: receivers know the sender's planned positions to within this radius at the
        stamp (a lossy codec, an event trigger's threshold, the sender's navigation error);
        the robust collision rows add it to the neighbour's radius (docs/safety.md).
    """

    sender: int
    stamp: int
    y_plan: FloatArray
    active: bool = True
    position_bound: float = 0.0


class MissionTrack(NamedTuple):
    """What every vehicle holds before the dive (docs/communication.md "Extrapolation along
    the mission"): the virtual leader's reference at every period and how fast a continued
    plan blends its velocity into the mission's."""

    grid: FloatArray
    """eta_r(p T_s), p = 0, 1, ... (rows, 5 columns, psi unwrapped); read-only."""
    blend: float
    """m per period per period: how much the continued plan's displacement per period
    relative to the mission's shrinks every period (an acceleration the fleet's bounds
    allow in any direction, so a vehicle can fly the continuation)."""


class Commitment(NamedTuple):
    """What a receiver knows of a sender's promise about the plan it holds from it
    (docs/safety.md "Broadcast commitment"): the sender's current plan is within
    ``width`` plus one link per entry of ``links`` of the held plan, shifted by the
    receivers' rule, whatever the held plan's age (:func:`auvdmpc.mpc.broadcast.broadcast_rho`)."""

    width: float
    """m (norm): the sender's current plan against its last broadcast at the first leads."""
    links: tuple[int, ...]
    """Ages at the current period of the sender's broadcasts after the held one that the
    receiver may not hold (in flight, lost, or the next one): one link each."""
    delta: float
    """m: delta_B, the box half-width per axis at the first leads (0: no links)."""
    growth: float
    """m: how much wider the box is per lead after them."""
    in_box: bool = True
    """Whether the current plan keeps the box (False: an event trigger's current plan may
    be a new, unconstrained broadcast)."""
    flat: int = BROADCAST_FIRST_LEAD
    """Leads up to which the funnel of a broadcast is ``delta`` wide (then ``growth`` more
    per lead; :func:`auvdmpc.mpc.broadcast.broadcast_widths`)."""


class BroadcastBox(NamedTuple):
    """The broadcast commitment a vehicle keeps (docs/safety.md "Broadcast commitment"):
    its last broadcast as its receivers decode it and the box around it."""

    message: Message
    """The vehicle's last broadcast, decoded (its stamp: the period of the plan)."""
    delta: float
    """m: delta_B, the box half-width per axis at the first leads."""
    growth: float
    """m: how much wider the box is per lead after them (at the broadcast)."""
    hold: int = 0
    """Periods until the plan that will be broadcast next (0: this period's)."""
    reserve: float = 0.0
    """m: the vehicle's QP keeps the box this much narrower (re-anchoring reserve)."""
    flat: int = BROADCAST_FIRST_LEAD
    """Leads up to which the funnel is ``delta`` wide (the leads a broadcast is in flight)."""


def shift_plan(y_plan: FloatArray, steps: int, extrapolation: Extrapolation = "hold") -> FloatArray:
    """Shift a plan forward by ``steps`` samples and continue it past its last sample.

    A plan computed at period s holds y(s+1..s+Np); at period k = s + steps the receiver
    needs y(k+1..k+Np) (docs/decisions.md "Communication"). The ``steps`` samples past the
    end are the last sample repeated (``"hold"``, the rule of that section, a constant
    extrapolation; :func:`auvdmpc.mpc.core.shift_and_hold`) or the last sample plus m
    times the last increment, m = 1, 2, ...
    (``"linear"``: the sender keeps its final planned velocity; a one-sample plan is held).
    Returns a new array (:func:`shift_plan_into` writes into one).

    Raises
    ------
    ValueError
        For ``steps < 0`` or an unknown ``extrapolation``.
    """
    return shift_plan_into(np.empty_like(y_plan), y_plan, steps, extrapolation)


def shift_plan_into(
    out: FloatArray, y_plan: FloatArray, steps: int, extrapolation: Extrapolation = "hold"
) -> FloatArray:
    """:func:`shift_plan` of the first ``out.shape[1]`` columns of ``y_plan``, into ``out``.

    ``out`` has the plan's length; with 3 columns it receives the shifted positions only
    (what collision avoidance needs). Returns ``out``.
    """
    if steps < 0:
        raise ValueError(f"steps: expected >= 0, got {steps}")
    if extrapolation not in ("hold", "linear"):
        raise ValueError(
            f"extrapolation: expected 'hold' or 'linear' (a 'mission' continuation needs "
            f"the mission: shift_plan_along), got {extrapolation!r}"
        )
    n, cols = out.shape
    if y_plan.shape[0] != n or y_plan.shape[1] < cols:
        raise ValueError(
            f"y_plan: expected {n} rows and at least {cols} columns, got {y_plan.shape}"
        )
    shift_and_hold(out, y_plan, steps)
    keep = max(n - steps, 0)
    if extrapolation == "linear" and n >= 2 and keep < n:
        src = y_plan if cols == y_plan.shape[1] else y_plan[:, :cols]
        # sample keep + m lies (steps - n + keep + m + 1) samples past the plan's end
        past = np.arange(keep, n) + steps - n + 1
        out[keep:] += past[:, None] * (src[-1] - src[-2])
    return out


#: Share of the smallest velocity increment of (u, v, w) (eq. (25)) a mission continuation
#: blends with per period: the rest is left for the mission's own turning and the
#: attitude, so the continuation stays within what a vehicle can fly.
MISSION_BLEND_SHARE = 0.5


def mission_track(
    grid: FloatArray, du_min: FloatArray, du_max: FloatArray, Ts: float
) -> MissionTrack:
    """The :class:`MissionTrack` of a fleet: ``grid`` eta_r(p T_s) (copied, read-only) and the
    blend :data:`MISSION_BLEND_SHARE` x the smallest |increment bound| of u, v, w times T_s."""
    lo = np.abs(np.asarray(du_min, dtype=float)[:3])
    hi = np.abs(np.asarray(du_max, dtype=float)[:3])
    step = float(np.minimum(lo, hi).min())
    if not (math.isfinite(step) and step > 0 and Ts > 0):
        raise ValueError(
            f"du_min, du_max, Ts: expected increment bounds around 0 and Ts > 0, got "
            f"{list(du_min)}, {list(du_max)}, {Ts!r}"
        )
    table = np.array(grid, dtype=float)
    if table.ndim != 2 or table.shape[1] < 3 or table.shape[0] < 2:
        raise ValueError(f"grid: expected (periods >= 2, 5) values, got shape {table.shape}")
    table.flags.writeable = False
    return MissionTrack(table, MISSION_BLEND_SHARE * step * Ts)


def shift_plan_along(
    out: FloatArray, y_plan: FloatArray, stamp: int, steps: int, track: MissionTrack
) -> FloatArray:
    """:func:`shift_plan_into` with the plan continued along the mission past its end.

    The plan of period ``stamp`` ends at period e = stamp + Np with the sample y(e). Past
    it, sample e + m is ``y(e) + eta_r(e + m) - eta_r(e)`` (the vehicle keeps its place
    relative to the mission: in formation, its slot) plus, in position, the plan's last
    displacement per period relative to the mission's, ``d = y(e) - y(e-1) - (eta_r(e) -
    eta_r(e-1))``, shrunk linearly by ``track.blend`` per period until it is 0 and summed.
    So the continuation's velocity goes from the plan's to the mission's at a bounded
    acceleration, and the continuations of two plans part by a bounded distance
    (docs/communication.md "Extrapolation along the mission"). Returns ``out``.
    """
    if steps < 0:
        raise ValueError(f"steps: expected >= 0, got {steps}")
    n, cols = out.shape
    if y_plan.shape[0] != n or y_plan.shape[1] < cols:
        raise ValueError(
            f"y_plan: expected {n} rows and at least {cols} columns, got {y_plan.shape}"
        )
    continue_along(out, y_plan, stamp, steps, track.grid, track.blend)
    return out


@njit(cache=True)
def continue_along(
    out: FloatArray, y_plan: FloatArray, stamp: int, steps: int, grid: FloatArray, blend: float
) -> None:
    """The kernel of :func:`shift_plan_along` (into ``out``, its first columns)."""
    n, cols = out.shape
    last = n - 1
    top = grid.shape[0] - 1
    end = min(max(stamp + n, 0), top)
    before = min(max(stamp + n - 1, 0), top)
    d = np.zeros(3)
    if n >= 2:
        for c in range(3):
            d[c] = (y_plan[last, c] - y_plan[last - 1, c]) - (grid[end, c] - grid[before, c])
    size = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    offset = np.zeros(3)
    done = 0
    for m in range(n):
        src = m + steps
        if src <= last:
            for c in range(cols):
                out[m, c] = y_plan[src, c]
            continue
        past = src - last
        while done < past:  # the continued displacement of period e + done
            done += 1
            share = max(0.0, 1.0 - done * blend / size) if size > 0.0 else 0.0
            for c in range(3):
                offset[c] += share * d[c]
        p = min(stamp + n + past, top)
        for c in range(cols):
            out[m, c] = y_plan[last, c] + grid[p, c] - grid[end, c]
            if c < 3:
                out[m, c] += offset[c]


@dataclass(frozen=True)
class LinkFaults:
    """Communication faults applied by :class:`PlanExchange` (docs/faults.md).

    Attributes
    ----------
    loss_probability
        Long-run fraction p of the messages lost on every directed link, in [0, 1].
    burst_length
        Messages lost in a row once a loss starts (L >= 1); L = 1 is independent losses.
        A burst starts with probability q = p / (p + L (1 - p)) on a link not in a burst,
        which makes the lost fraction p (a renewal cycle of L lost messages and a
        geometric number of received ones with mean L (1 - p) / p).
    delay_periods
        Whole controller periods d every message spends in transit.
    down_from
        (N, N + 1) period index from which link (receiver i, sender j) delivers nothing;
        column N is the virtual leader; :data:`NEVER` for a link that stays up.
    seed
        Seed of the loss draws (the scenario's ``faults`` stream).
    """

    loss_probability: float = 0.0
    burst_length: int = 1
    delay_periods: int = 0
    down_from: IntArray | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 <= self.loss_probability <= 1.0:
            raise ValueError(
                f"loss_probability: expected a value in [0, 1], got {self.loss_probability!r}"
            )
        if self.burst_length < 1:
            raise ValueError(f"burst_length: expected an integer >= 1, got {self.burst_length}")
        if self.delay_periods < 0:
            raise ValueError(f"delay_periods: expected an integer >= 0, got {self.delay_periods}")

    @property
    def burst_start_probability(self) -> float:
        """q = p / (p + L (1 - p)): the chance that a loss burst starts on an idle link."""
        p, L = self.loss_probability, self.burst_length
        return p / (p + L * (1.0 - p)) if p > 0 else 0.0


@dataclass(frozen=True)
class _Transit:
    """Messages on their way: readable from period ``due`` on."""

    due: int
    messages: list[Message]


@njit(cache=True)
def _bounding_sphere(plan: FloatArray, centre: FloatArray) -> float:
    """Centre (written to ``centre``) and radius of the box around a plan's positions.

    A plan with a non-finite position gets a NaN radius: it is nobody's candidate.
    """
    radius2 = 0.0
    for c in range(3):
        lo = plan[0, c]
        hi = plan[0, c]
        for m in range(plan.shape[0]):
            x = plan[m, c]
            if not np.isfinite(x):
                return np.nan
            lo = min(lo, x)
            hi = max(hi, x)
        centre[c] = 0.5 * (lo + hi)
        radius2 += (hi - lo) * (hi - lo)
    return 0.5 * np.sqrt(radius2)


@njit(cache=True)
def _aligned_gap_below(a: FloatArray, b: FloatArray, radius: float) -> bool:
    """Whether two plans of the same length and stamp come within ``radius`` at some
    common sample (the pairs collision avoidance compares, (26))."""
    r2 = radius * radius
    for m in range(a.shape[0]):
        d2 = 0.0
        for c in range(3):
            d = a[m, c] - b[m, c]
            d2 += d * d
        if d2 < r2:
            return True
    return False


@njit(cache=True)
def _close_pairs(
    centres: FloatArray,
    spans: FloatArray,
    has: NDArray[np.bool_],
    radius: float,
    positions: FloatArray,
    stamps: IntArray,
    aligned: bool,
    starts: IntArray,
    others: IntArray,
) -> None:
    """All pairs of spheres closer than ``radius`` (gap between surfaces), as CSR rows:
    the candidates of i are ``others[starts[i]:starts[i + 1]]``. With ``aligned``, a pair
    of plans with the same stamp must also come within ``radius`` at a common sample."""
    n = centres.shape[0]
    m = 0
    for i in range(n):
        starts[i] = m
        if not has[i]:
            continue
        for j in range(n):
            if j == i or not has[j]:
                continue
            d2 = 0.0
            for c in range(3):
                d = centres[i, c] - centres[j, c]
                d2 += d * d
            if not np.sqrt(d2) - spans[i] - spans[j] < radius:  # NaN (a bad plan): no
                continue
            if aligned and stamps[i] == stamps[j]:
                if not _aligned_gap_below(positions[i], positions[j], radius):
                    continue
            others[m] = j
            m += 1
    starts[n] = m


class PlanExchange:
    """Mailboxes of the fleet: what every AUV holds from every other and from the leader.

    Parameters
    ----------
    n_auv
        Number of vehicles.
    adjacency
        (N, N) weights, ``adjacency[i, j] > 0`` if AUV i hears AUV j.
    faults
        Communication faults; None (or all off) delivers every message at once.
    widening
        ``widening(age, position_bound)`` [m]: how much farther than the search radius a
        plan of that age must be looked for (the robust rows' radius beyond r_s,
        docs/safety.md "Who enters the QP"); None: no widening.
    launch_known
        Whether every vehicle knows every other's launch pose (the plan of stamp
        :data:`~auvdmpc.mpc.safety.START_STAMP`) for collision avoidance whatever the link
        does to it (:meth:`proximity_plan`; docs/safety.md "Launch poses"). The mailboxes
        (:meth:`received`, the formation's neighbour plans) still get it over the link.

    Notes
    -----
    Timing: a plan an AUV posts at the end of period k (stamp k) is readable from period
    k + 1 + d; the leader's plan of period k (stamp k) from period k + d, where d is
    ``faults.delay_periods``. Each post delivers every message due by the next read (the
    next period for :meth:`post`, this one for :meth:`post_leader`), so the mailboxes are
    up to date whenever a controller reads them.
    """

    def __init__(
        self,
        n_auv: int,
        adjacency: FloatArray,
        faults: LinkFaults | None = None,
        widening: Callable[[int, float], float] | None = None,
        launch_known: bool = False,
    ) -> None:
        adjacency = np.asarray(adjacency, dtype=float)
        if adjacency.shape != (n_auv, n_auv):
            raise ValueError(f"adjacency: expected shape ({n_auv}, {n_auv}), got {adjacency.shape}")
        self.n_auv = n_auv
        self.adjacency = adjacency.copy()
        self._neighbours = [np.flatnonzero(adjacency[i] > 0) for i in range(n_auv)]
        self._latest: list[Message | None] = [None] * n_auv
        # Bounding sphere of every newest plan, computed once when it arrives.
        self._centres = np.zeros((n_auv, 3))
        self._spans = np.zeros(n_auv)
        self._has_plan = np.zeros(n_auv, dtype=np.bool_)
        # Positions of the newest plans (when every plan has one length), for the test at
        # common samples; without faults a receiver holds exactly these plans.
        self._positions = np.zeros((n_auv, 0, 3))
        self._stamps = np.zeros(n_auv, dtype=np.int64)
        self._aligned = True
        self._widening = widening
        self._widened = np.zeros(n_auv)
        self._leader: Message | None = None
        self._transit: deque[_Transit] = deque()
        self.launch_known = launch_known
        """Whether the launch poses (stamp :data:`START_STAMP`) are known to every vehicle
        for collision avoidance (:meth:`proximity_plan`; the robust rows)."""
        self._launch: list[Message | None] = [None] * n_auv
        self.messages_lost = 0
        """Link deliveries lost so far (receiver-sender pairs, the leader's included)."""
        self.messages_delivered = 0
        """Link deliveries that arrived so far (counted only when faults are on)."""
        self.faults = faults
        self._faulty = faults is not None and (
            faults.loss_probability > 0
            or faults.delay_periods > 0
            or (faults.down_from is not None and bool(np.any(faults.down_from < NEVER)))
        )
        if faults is not None and faults.down_from is not None:
            if faults.down_from.shape != (n_auv, n_auv + 1):
                raise ValueError(
                    f"faults.down_from: expected shape ({n_auv}, {n_auv + 1}), "
                    f"got {faults.down_from.shape}"
                )
        if self._faulty:
            assert faults is not None
            self._delay = faults.delay_periods
            self._held = np.full((n_auv, n_auv + 1), None, dtype=object)
            self._burst_left = np.zeros((n_auv, n_auv + 1), dtype=np.int64)
            self._down_from = (
                np.full((n_auv, n_auv + 1), NEVER, dtype=np.int64)
                if faults.down_from is None
                else faults.down_from.astype(np.int64)
            )
            self._rng = np.random.default_rng(faults.seed)
        else:
            self._delay = 0

    # -- sending ---------------------------------------------------------------------------
    def post(self, messages: list[Message]) -> None:
        """Broadcast this period's AUV plans (readable from the next period, plus delay)."""
        if not messages:
            return
        stamp = max(m.stamp for m in messages)
        if stamp <= START_STAMP and self.launch_known:
            for msg in messages:  # the proximity search sees them from period 0
                self._launch[msg.sender] = msg
                self._keep_latest(msg)
        self._transit.append(_Transit(stamp + 1 + self._delay, list(messages)))
        self._deliver_due(stamp + 1)

    def post_leader(self, message: Message) -> None:
        """Broadcast the virtual leader's plan of this period (readable now, plus delay)."""
        if message.sender != LEADER:
            raise ValueError(f"message.sender: expected LEADER ({LEADER}), got {message.sender}")
        self._transit.append(_Transit(message.stamp + self._delay, [message]))
        self._deliver_due(message.stamp)

    # -- delivery --------------------------------------------------------------------------
    def _deliver_due(self, k: int) -> None:
        """Move every message readable at period ``k`` into the mailboxes.

        Posts arrive in period order with a constant delay, so the queue is sorted by due
        period and only its front needs checking.
        """
        while self._transit and self._transit[0].due <= k:
            item = self._transit.popleft()
            for msg in item.messages:
                if msg.sender == LEADER:
                    self._leader = msg
                else:
                    self._keep_latest(msg)
            if self._faulty:
                self._deliver_links(item.due, item.messages)

    def _keep_latest(self, msg: Message) -> None:
        """``msg`` is its sender's newest arrived broadcast (what the proximity search reads)."""
        j = msg.sender
        self._latest[j] = msg
        self._spans[j] = _bounding_sphere(msg.y_plan, self._centres[j])
        self._has_plan[j] = True
        self._keep_positions(j, msg)

    def _keep_positions(self, j: int, msg: Message) -> None:
        length = msg.y_plan.shape[0]
        if self._positions.shape[1] != length:
            if self._has_plan.sum() > 1:  # plans of different lengths: spheres only
                self._aligned = False
                return
            self._positions = np.zeros((self.n_auv, length, 3))
        self._positions[j] = msg.y_plan[:, :3]
        self._stamps[j] = msg.stamp

    def _deliver_links(self, due: int, messages: list[Message]) -> None:
        """Per-link loss and link-down decisions for one batch arriving at period ``due``."""
        assert self.faults is not None
        n = self.n_auv
        cols = np.array([n if m.sender == LEADER else m.sender for m in messages], dtype=np.intp)
        lost = self._down_from[:, cols] <= due
        q = self.faults.burst_start_probability
        if q > 0:
            left = self._burst_left[:, cols]
            in_burst = left > 0
            start = ~in_burst & (self._rng.random(left.shape) < q)
            lost |= in_burst | start
            self._burst_left[:, cols] = np.where(
                in_burst, left - 1, np.where(start, self.faults.burst_length - 1, 0)
            )
        own = cols[None, :] == np.arange(n)[:, None]  # a sender does not receive itself
        arrived = ~lost & ~own
        # stamps grow with the period and the delay is constant: an arrival is never older
        batch = np.empty(len(messages), dtype=object)
        batch[:] = messages
        self._held[:, cols] = np.where(arrived, batch[None, :], self._held[:, cols])
        n_arrived = int(arrived.sum())
        self.messages_delivered += n_arrived
        self.messages_lost += int((~own).sum()) - n_arrived

    # -- reading ---------------------------------------------------------------------------
    def latest(self, j: int) -> Message | None:
        """The newest plan AUV j has broadcast that has arrived (before any link loss)."""
        return self._latest[j]

    def received(self, i: int, j: int) -> Message | None:
        """The newest plan AUV i holds from AUV j (j = :data:`LEADER`: the leader's), or None."""
        if not self._faulty:
            return self._leader if j == LEADER else self._latest[j]
        held: Message | None = self._held[i, self.n_auv if j == LEADER else j]
        return held

    def proximity_plan(self, i: int, j: int) -> Message | None:
        """The plan of AUV j that AUV i's collision avoidance uses: the newest it holds,
        else (with :attr:`launch_known`) j's launch pose, which every vehicle knows before
        the dive, whatever the link did to it (docs/safety.md "Launch poses"); None: none."""
        held = self.received(i, j)
        if held is None and self.launch_known:
            return self._launch[j]
        return held

    def commitment(self, i: int, j: int, k: int) -> Commitment | None:
        """What AUV i knows at period k of AUV j's promise about the plan it holds from j;
        None: no promise (today's exchange: every plan is broadcast)."""
        return None

    def broadcast_reference(self, j: int, k: int) -> BroadcastBox | None:
        """AUV j's last broadcast as its receivers decode it and the box it keeps its plan
        of period k in around it (docs/safety.md "Broadcast commitment"); None: no
        broadcast commitment (today's exchange)."""
        return None

    def neighbours(self, i: int) -> NDArray[np.intp]:
        """Indices j with a_ij > 0 (the graph neighbours N_i of Section 2.2)."""
        return self._neighbours[i]

    @property
    def _exact_test(self) -> bool:
        """Whether pairs may also be tested at common samples: every plan has one length
        and every receiver holds the newest plans (no link faults)."""
        return self._aligned and not self._faulty

    def proximity_candidates(self, radius: float, k: int | None = None) -> list[NDArray[np.intp]]:
        """For every AUV, the other AUVs whose plans may come within ``radius`` of its own.

        With a ``widening`` and the period ``k``, every plan's sphere is widened by
        ``widening(k - stamp, position_bound)`` of its newest arrived broadcast (and the
        test at common samples is skipped), so every vehicle a robust row may need is found
        by the same search (docs/safety.md "Who enters the QP").

        Each plan is bounded by a sphere (centre, radius); two plans can only come within
        ``radius`` if their spheres do. Without link faults, two plans of the same period
        must also come within ``radius`` at a common sample (the samples collision
        avoidance compares, (26); a plan shifted by the same steps on both sides keeps
        its pairs). Small fleets compare every pair of spheres in one
        compiled pass; larger ones query a k-d tree over the centres, so the search stays
        O(N log N). The newest arrived broadcasts are searched (who is within acoustic
        range); each receiver then reads its own copy with :meth:`received`.
        """
        n = self.n_auv
        out: list[NDArray[np.intp]] = [_NO_CANDIDATES] * n
        spans = self._spans
        exact = self._exact_test
        if self._widening is not None and k is not None:
            for j, msg in enumerate(self._latest):
                if msg is not None:
                    self._widened[j] = self._widening(k - msg.stamp, msg.position_bound)
            spans = self._spans + self._widened
            exact = False
        if n <= _BRUTE_FORCE_FLEET:
            starts = np.empty(n + 1, dtype=np.intp)
            others = np.empty(n * (n - 1), dtype=np.intp)
            _close_pairs(
                self._centres, spans, self._has_plan, radius, self._positions,
                self._stamps, exact, starts, others,
            )  # fmt: skip
            found = others[: starts[n]].copy()
            return [found[starts[i] : starts[i + 1]] for i in range(n)]
        idx = np.flatnonzero(self._has_plan & np.isfinite(spans))  # no bad plans
        if idx.size < 2:
            return out
        centres = self._centres[idx]
        spans = spans[idx]
        tree = cKDTree(centres)
        reach = radius + 2.0 * float(spans.max())
        pairs = tree.query_pairs(reach, output_type="ndarray")
        if pairs.size == 0:
            return out
        a, b = pairs[:, 0], pairs[:, 1]
        keep = np.linalg.norm(centres[a] - centres[b], axis=1) - spans[a] - spans[b] < radius
        if exact:
            same = self._stamps[idx[a]] == self._stamps[idx[b]]
            gap = np.linalg.norm(self._positions[idx[a]] - self._positions[idx[b]], axis=2).min(
                axis=1
            )
            keep &= ~same | (gap < radius)
        a = idx[a[keep]]
        b = idx[b[keep]]
        both = np.concatenate([a, b])
        other = np.concatenate([b, a])
        order = np.argsort(both, kind="stable")
        both = both[order]
        other = other[order]
        bounds = np.searchsorted(both, np.arange(n + 1))
        for i in range(n):
            if bounds[i + 1] > bounds[i]:
                out[i] = other[bounds[i] : bounds[i + 1]]
        return out
