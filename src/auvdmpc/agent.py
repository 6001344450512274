"""One vehicle's on-board stack: disturbance observer, outer and inner MPC (Figure 2).

An :class:`Agent` is the unit a real vehicle would run. It knows only its own nominal
model, its own measurements and the messages it receives (the virtual leader's reference
and neighbours' plans); it never sees the true plant or another agent's state. Given a
measurement and its inbox it returns the force to apply and the message to broadcast.

Schemes (docs/decisions.md "Simulation"):

* ``a``/``b``: FTESO + dual loop; the outer loop (eqs. 18-33) plans the velocity, the inner
  loop (eqs. 34-42) plans tau with the disturbance estimate fed forward. Scheme (a) uses
  Laguerre parameterisation (eqs. 43-53) in both loops, (b) standard increments.
* ``c``: the standard single-loop DMPC (no observer).

Under faults (docs/faults.md) the agent works with what it has:

* a neighbour's or the leader's plan that is older than usual is shifted by its age and
  continued past its end (``AgentConfig.stale_extrapolation``); a plan older than its
  own length (nothing of it was predicted for now) is dropped; the step reports which
  plans were stale and how old they were;
* a neighbour whose actuators stopped is dropped from the formation cost (30) but kept
  for collision avoidance (26)-(28);
* with no leader plan and no neighbour plan left, the vehicle tracks its own previous
  plan, shifted and held at its end (it finishes what it planned and keeps station
  there), instead of having no target at all;
* a stopped agent applies no force and broadcasts its sensed pose;
* told of a degraded actuator, it takes a controller with the new bounds
  (:meth:`Agent.replace_controller`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from auvdmpc.mpc import InnerLoop, LoopMemory, OuterLoop, SingleLoop, SolveStats
from auvdmpc.mpc.broadcast import Broadcast, broadcast_rho
from auvdmpc.mpc.safety import SafetyAction, anchor_error, plans_apart, uncommitted
from auvdmpc.network import (
    LEADER,
    BroadcastBox,
    Commitment,
    Extrapolation,
    Message,
    MissionTrack,
    shift_plan,
    shift_plan_along,
    shift_plan_into,
)
from auvdmpc.observers import DisturbanceObserver
from auvdmpc.scheme import Scheme

FloatArray = NDArray[np.float64]
#: A neighbour's plan as the cost (30) uses it: (y_j shifted to k+1..k+Np, r_ij, a_ij).
NeighbourPlan = tuple[FloatArray, FloatArray, float]

#: ``AgentStep.leader_age`` when no leader plan was used (logged as is).
NO_LEADER_PLAN = -1


@dataclass(frozen=True)
class AgentConfig:
    """What one vehicle knows about its place in the fleet (never another's state).

    Raises
    ------
    ValueError
        For a scheme that is not one of :class:`~auvdmpc.scheme.Scheme`.
    """

    index: int
    """0-based vehicle index (AUV number - 1)."""
    offset: FloatArray
    """Formation offset r_if (5,) in the earth frame (Section 4)."""
    neighbours: tuple[int, ...]
    """Graph neighbours N_i: vehicles whose plans enter the cost (30)."""
    neighbour_weights: tuple[float, ...]
    """a_ij for each neighbour."""
    neighbour_offsets: FloatArray
    """r_ij = r_if - r_jf per neighbour, shape (len(neighbours), 5)."""
    hears_leader: bool
    """Whether the y_if term of (30) is present (the vehicle hears the virtual leader)."""
    scheme: Scheme | str
    """The scheme (:class:`~auvdmpc.scheme.Scheme`; a letter ``a``, ``b`` or ``c`` is
    converted on construction)."""
    stale_extrapolation: Extrapolation = "linear"
    """How a stale plan (a neighbour's older than one period, the leader's older than this
    period) is continued past its last sample; fresh plans follow docs/decisions.md
    "Communication" (hold the last sample); ``"mission"`` needs :attr:`mission`."""
    mission: MissionTrack | None = None
    """The mission loaded before the dive, for the ``"mission"`` extrapolation
    (docs/communication.md "Extrapolation along the mission")."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "scheme", Scheme.parse(self.scheme))
        if self.stale_extrapolation == "mission" and self.mission is None:
            raise ValueError(
                "stale_extrapolation: 'mission' expected a mission (AgentConfig.mission), got none"
            )


@dataclass
class AgentStep:
    """What one controller period of one vehicle produced (for logging)."""

    tau: FloatArray
    message: Message
    v_cmd: FloatArray
    outer_stats: SolveStats | None
    """Outer (or single-loop) QP statistics; None when no QP ran (a stopped vehicle)."""
    inner_stats: SolveStats | None
    slack: float
    n_ca_rows: int
    compute_time: float
    stale_neighbours: tuple[int, ...] = field(default=())
    """Graph neighbours whose plan was missing, stopped or older than one period."""
    plan_age: int = 0
    """Age k - stamp of the oldest neighbour or proximity plan used (periods; 0: none)."""
    leader_age: int = 0
    """Age of the leader's plan used (0 fresh; :data:`NO_LEADER_PLAN` none: not heard, none
    arrived or expired, and the y_if term of (30) is dropped)."""
    safety_action: int = 0
    """:class:`~auvdmpc.mpc.safety.SafetyAction` of the period (robust collision form)."""
    tube_error: float = math.nan
    """||p(k) - y(k|k-1)|| of the own previous plan [m] (NaN: none; docs/safety.md A1)."""
    broadcast_breach: float = float("nan")
    """Largest excess of the plan over the broadcast commitment's box [m] (0: kept; NaN:
    no commitment this period; docs/safety.md "Broadcast commitment")."""


class Flight(NamedTuple):
    """What a vehicle keeps of one period's step, to fly that plan on when its later
    steps are not applied (a missed real-time deadline: :meth:`Agent.flight`,
    :meth:`Agent.resume`, docs/protocol.md "Deadline misses")."""

    message: Message
    """The plan broadcast at period s = ``message.stamp``."""
    loops: tuple[LoopMemory, ...]
    """The loops' memories after that step: (outer, inner), or (single,)."""
    schedule: FloatArray
    """The planned forces tau(s+1..s+Np-1|s), (Np - 1, 5): what the plant gets in the
    periods after s that the vehicle misses."""


# Plain records (slots): built every vehicle and period, where a NamedTuple costs three
# times as much (BENCHMARKS.md "Side by side").
@dataclass(slots=True)
class _Planned:
    """What the controllers of one period planned (before it is logged)."""

    tau: FloatArray
    y_plan: FloatArray
    v_cmd: FloatArray
    outer_stats: SolveStats
    inner_stats: SolveStats | None
    n_ca_rows: int
    action: SafetyAction
    breach: float = float("nan")


@dataclass(slots=True)
class _Received:
    """What the controllers of one period plan from (the messages, shifted to k+1..k+Np)."""

    y_f: FloatArray | None
    neighbours: list[NeighbourPlan]
    others: FloatArray
    ages: NDArray[np.int64] | None
    """Robust rows only (None otherwise: nothing reads them)."""
    bounds: FloatArray | None
    cold: NDArray[np.bool_] | None
    """Which of ``others`` are their sender's first plan (docs/safety.md "Cold start")."""
    caps: FloatArray | None = None
    """Per plan in ``others``: its sender's broadcast commitment as a bound [m] (inf: none)."""
    broadcast: Broadcast | None = None
    """The broadcast commitment this vehicle keeps (docs/safety.md)."""
    pruned: int = 0
    """Proximity plans left out of ``others`` as too far for any row (robust rows)."""


class Agent:
    """Observer + controllers of one AUV.

    Parameters
    ----------
    config
        Place in the fleet.
    observer
        Active disturbance observer (None in scheme c).
    outer, inner
        Dual-loop controllers (schemes a, b).
    single
        Single-loop controller (scheme c).
    shadow_observers
        Extra observers run on the same signals for comparison; logged only, never fed
        to a controller.
    tau0
        tau(-1), the force before the first period (Section 4: zero).
    """

    def __init__(
        self,
        config: AgentConfig,
        *,
        observer: DisturbanceObserver | None,
        outer: OuterLoop | None = None,
        inner: InnerLoop | None = None,
        single: SingleLoop | None = None,
        shadow_observers: Sequence[DisturbanceObserver] = (),
        tau0: FloatArray | None = None,
    ) -> None:
        scheme = Scheme.parse(config.scheme)
        if scheme.dual_loop:
            if outer is None or inner is None:
                raise ValueError(f"scheme {scheme.value!r} needs an outer and an inner loop")
        elif single is None:
            raise ValueError(f"scheme {scheme.value!r} needs a single-loop controller")
        self.scheme = scheme
        self._dual_loop = scheme.dual_loop
        self.config = config
        self.observer = observer
        self.shadow_observers = tuple(shadow_observers)
        self.outer = outer
        self.inner = inner
        self.single = single
        self.tau_prev = np.zeros(5) if tau0 is None else np.array(tau0, dtype=float)
        self.v_prev = np.zeros(5)
        self.stopped = False
        """Whether the actuators have stopped (see :meth:`stop`)."""
        self._own_plan: Message | None = None
        self._no_estimate = np.zeros(5)
        # The received plans shifted to k+1..k+Np, rewritten every period (the controllers
        # read them during the solve and keep nothing of them).
        horizon = self._horizon()
        self._y_f = np.empty((horizon, 5))
        self._neighbour_y = np.empty((len(config.neighbours), horizon, 5))
        self._others = np.empty((0, horizon, 3))
        self._ages = np.empty(0, dtype=np.int64)
        self._bounds = np.empty(0)
        loop = self.single if config.scheme == "c" else self.outer
        assert loop is not None
        # robust rows: plans older than their length are kept (they get the radius of their
        # age, docs/safety.md), and the rows need each plan's age and declared bound
        self._robust = loop.settings.collision.robust
        self._position_margin = 0.0
        self._caps = np.empty(0)
        self._rho_cache: dict[Commitment, float] = {}

    # -- faults ---------------------------------------------------------------------------
    def stop(self) -> None:
        """The actuators stop for good: tau = 0 from now on, and no more QPs.

        The vehicle still measures its pose and broadcasts it as a constant plan marked
        inactive, so the others keep clear of it (collision avoidance) without following
        it (formation cost).
        """
        self.stopped = True
        self.tau_prev = np.zeros(5)
        self.v_prev = np.zeros(5)

    def replace_controller(self, controller: InnerLoop | SingleLoop) -> None:
        """Use ``controller`` (the same loop with new force bounds) from the next period on.

        For an actuator fault the controller is told about: the force bounds (39) shrink,
        and tau(k-1) is clipped into them, since the plant delivered at most the new bound.

        Raises
        ------
        ValueError
            When ``controller`` is not the kind of loop this agent's scheme uses.
        """
        expected = InnerLoop if self._dual_loop else SingleLoop
        if not isinstance(controller, expected):
            raise ValueError(
                f"controller: expected {expected.__name__} for scheme {self.scheme.value!r}, "
                f"got {type(controller).__name__}"
            )
        s = controller.settings
        self.tau_prev = np.clip(self.tau_prev, np.array(s.tau_min), np.array(s.tau_max))
        if isinstance(controller, SingleLoop):
            self.single = controller
        else:
            self.inner = controller

    def set_position_margin(self, margin: float) -> None:
        """Widen this vehicle's collision rows by its own position uncertainty [m]
        (docs/navigation.md "Collision margins"), from the next period on; the broadcast
        plans declare it as their ``position_bound`` (docs/safety.md)."""
        loop = self.outer if self._dual_loop else self.single
        assert loop is not None
        loop.set_position_margin(margin)
        self._position_margin = float(margin)

    # -- plant rate -----------------------------------------------------------------------
    @property
    def observers(self) -> tuple[DisturbanceObserver, ...]:
        """The active observer first (if any), then the shadow observers.

        They run at the plant rate over each period, on this vehicle's measurements; a
        simulator runs the whole fleet's in one call (:class:`auvdmpc.observers.bank.ObserverBank`).
        """
        active = () if self.observer is None else (self.observer,)
        return active + self.shadow_observers

    def reset_observers(self, eta: FloatArray, nu: FloatArray) -> None:
        """Initialise every observer from the first measurement (z1_hat = z1(0))."""
        for obs in self.observers:
            obs.reset(eta, nu)

    @property
    def tau_d_hat(self) -> FloatArray:
        """Disturbance estimate fed forward (zero without an observer)."""
        if self.observer is None:
            return np.zeros(5)
        return self.observer.tau_d_hat

    # -- controller rate ------------------------------------------------------------------
    def _shift_into(self, out: FloatArray, k: int, msg: Message, fresh_age: int) -> FloatArray:
        """A received plan at period k: fresh ones held past the end, stale ones extrapolated."""
        age = k - msg.stamp
        how: Extrapolation = "hold" if age <= fresh_age else self.config.stale_extrapolation
        return self._continued(out, msg, age, how)

    def _continued(self, out: FloatArray, msg: Message, age: int, how: Extrapolation) -> FloatArray:
        """``msg``'s plan shifted by ``age`` into ``out``, continued past its end by ``how``."""
        if how == "mission":
            assert self.config.mission is not None  # AgentConfig checks it
            return shift_plan_along(out, msg.y_plan, msg.stamp, age, self.config.mission)
        return shift_plan_into(out, msg.y_plan, age, how)

    @staticmethod
    def _expired(k: int, msg: Message) -> bool:
        """Whether a plan is older than its length: none of it was predicted for k+1 on."""
        return k - msg.stamp > msg.y_plan.shape[0]

    def _formation_target(self, k: int, leader: Message) -> FloatArray:
        """y_if = eta_r + r_if at k+1..k+Np from the leader's plan (eq. (30))."""
        if leader.stamp == k:  # this period's plan: nothing to shift
            return np.add(leader.y_plan, self.config.offset, out=self._y_f)
        y_f = self._shift_into(self._y_f, k, leader, 0)
        y_f += self.config.offset
        return y_f

    def _neighbour_plans(
        self, k: int, inbox: Sequence[Message | None]
    ) -> tuple[list[NeighbourPlan], tuple[int, ...], int]:
        """(y_j shifted to k+1..k+Np, r_ij, a_ij) per neighbour heard, the stale ones and the
        oldest age used."""
        cfg = self.config
        plans: list[NeighbourPlan] = []
        stale: list[int] = []
        oldest = 0
        for n, msg in enumerate(inbox):
            if msg is None or not msg.active or self._expired(k, msg):
                stale.append(cfg.neighbours[n])
                continue
            age = k - msg.stamp
            if age > 1:
                stale.append(cfg.neighbours[n])
            oldest = max(oldest, age)
            y_j = self._shift_into(self._neighbour_y[n], k, msg, 1)
            plans.append((y_j, cfg.neighbour_offsets[n], cfg.neighbour_weights[n]))
        return plans, tuple(stale), oldest

    def _others_near(
        self, k: int, proximity: Sequence[Message], own: FloatArray | None = None
    ) -> tuple[FloatArray, NDArray[np.int64] | None, FloatArray | None, bool, int, int]:
        """Positions (n_o, Np, 3) of the usable proximity plans at k+1..k+Np, their ages and
        declared position bounds (robust rows only, else None: nothing reads them), whether
        one is uncommitted (a first plan or a launch pose), the oldest age and how many plans were
        left out as too far for any row.

        ``own``: the plan the robust rows are linearised around (:attr:`OuterLoop.collision_plan`);
        a plan one period old that stays beyond :meth:`SafetyLayer.reach` of it at every
        sample the rows compare is left out (docs/safety.md "Who enters the QP"): it would
        give no row, and its shift and radii cost more than the test."""
        if len(proximity) > self._others.shape[0]:
            self._others = np.empty((len(proximity), *self._others.shape[1:]))
            self._ages = np.empty(len(proximity), dtype=np.int64)
            self._bounds = np.empty(len(proximity))
        robust = self._robust
        layer = None if own is None or self.outer is None else self.outer.safety
        n_used = 0
        oldest = 0
        pruned = 0
        cold = False
        for msg in proximity:
            if not robust and self._expired(k, msg):
                continue
            age = k - msg.stamp
            oldest = max(oldest, age)
            if layer is not None and age == 1:
                assert own is not None
                reach = layer.reach(1, msg.position_bound + self._position_margin)
                if plans_apart(own, msg.y_plan, reach):
                    pruned += 1
                    continue
            self._shift_into(self._others[n_used], k, msg, 1)
            if robust:
                self._ages[n_used] = age
                self._bounds[n_used] = msg.position_bound
                cold = cold or uncommitted(msg.stamp)
            n_used += 1
        if not robust:
            return self._others[:n_used], None, None, False, oldest, 0
        others = self._others[:n_used]
        return others, self._ages[:n_used], self._bounds[:n_used], cold, oldest, pruned

    def _commitments(
        self,
        k: int,
        proximity: Sequence[Message],
        commitments: Sequence[Commitment | None] | None,
        broadcast: BroadcastBox | None,
    ) -> tuple[FloatArray | None, Broadcast | None]:
        """The caps of the proximity plans used (docs/safety.md "Broadcast commitment";
        None: no commitment known) and the broadcast commitment to keep (dual loop only)."""
        safety = None if self.outer is None or not self._dual_loop else self.outer.safety
        if safety is None:
            return None, None
        committed = None
        if broadcast is not None:
            msg = broadcast.message
            ref = self._continued(
                np.empty((msg.y_plan.shape[0], 3)), msg, k - msg.stamp,
                self.config.stale_extrapolation,
            )  # fmt: skip
            b = broadcast
            committed = Broadcast(ref, b.delta, b.growth, b.hold, b.reserve, b.flat)
        if commitments is None or not any(c is not None for c in commitments):
            return None, committed
        caps = []
        for msg, c in zip(proximity, commitments, strict=True):
            if self._expired(k, msg) and not self._robust:
                continue  # as in _others_near
            if c is None:
                caps.append(np.inf)
                continue
            rho = self._rho_cache.get(c)
            if rho is None:
                if len(self._rho_cache) >= 256:
                    self._rho_cache.clear()
                rho = self._rho_cache[c] = broadcast_rho(
                    safety.model, c.width, c.links, c.delta, c.growth, c.in_box, c.flat
                )
            caps.append(rho)
        return np.array(caps), committed

    def _prunes_against(self, commitments: Sequence[Commitment | None] | None) -> FloatArray | None:
        """The plan far proximity plans are tested against (:meth:`_others_near`), or None:
        no test (not the dual loop's robust rows, senders' promises, or no plan yet)."""
        if not (self._robust and self._dual_loop) or commitments is not None:
            return None
        assert self.outer is not None
        return self.outer.collision_plan

    def _tube_error(self, k: int, eta: FloatArray) -> float:
        """||p(k) - y(k|k-1)|| of the own plan of the previous period (NaN: none)."""
        own = self._own_plan
        if own is None or own.stamp != k - 1:
            return math.nan
        return float(anchor_error(eta, own.y_plan))

    def _own_target(self, k: int, eta: FloatArray) -> FloatArray:
        """Own previous plan shifted to k+1..k+Np and held (the pose now before any plan)."""
        if self._own_plan is None:
            return np.repeat(np.asarray(eta, dtype=float)[None, :], self._horizon(), axis=0)
        return shift_plan(self._own_plan.y_plan, k - self._own_plan.stamp, "hold")

    def step(
        self,
        k: int,
        eta: FloatArray,
        nu: FloatArray,
        leader_plan: Message | FloatArray | None,
        inbox: Sequence[Message | None],
        proximity: Sequence[Message],
        commitments: Sequence[Commitment | None] | None = None,
        broadcast: BroadcastBox | None = None,
    ) -> AgentStep:
        """One controller period (Figure 2).

        Parameters
        ----------
        k
            Period index.
        eta, nu
            This vehicle's measured pose and velocity.
        leader_plan
            The newest plan received from the virtual leader (eta_r(s+1..s+Np) sent at
            period s), or None if none arrived or the vehicle does not hear the leader; an
            (Np, 5) array is this period's plan eta_r(k+1..k+Np).
        inbox
            Newest message received from each graph neighbour (None if never received), in
            the order of ``config.neighbours``.
        proximity
            Newest messages of the vehicles that may come within r_d (collision avoidance).
        commitments
            Robust rows: per proximity message, what this vehicle knows of its sender's
            broadcast commitment (None: nothing; docs/safety.md "Broadcast commitment").
        broadcast
            Robust rows: this vehicle's last broadcast as decoded and delta_B, the box it
            keeps its plan in around it and its growth per lead (None: no broadcast
            commitment).
        """
        start = time.perf_counter()
        cfg = self.config
        if self.stopped:
            return self._stopped_step(k, eta, start)
        leader = (
            Message(sender=LEADER, stamp=k, y_plan=np.asarray(leader_plan, dtype=float))
            if isinstance(leader_plan, np.ndarray)
            else leader_plan
        )
        leader_age = NO_LEADER_PLAN
        y_f = None
        if leader is not None and cfg.hears_leader and not self._expired(k, leader):
            leader_age = k - leader.stamp
            y_f = self._formation_target(k, leader)
        neighbours, stale, plan_age = self._neighbour_plans(k, inbox)
        if y_f is None and not neighbours:
            y_f = self._own_target(k, eta)
        # the dual loop's robust rows leave out plans too far for any row, unless senders'
        # promises come with them (their caps follow the proximity list)
        own = self._prunes_against(commitments)
        near = self._others_near(k, proximity, own)
        others, ages, bounds, any_cold, others_age, pruned = near
        # only the robust rows log it (BENCHMARKS.md "Side by side")
        tube_error = self._tube_error(k, eta) if self._robust else math.nan
        # None: no first plan among them (the radii read it so; BENCHMARKS.md "Safety layer")
        cold = uncommitted(k - ages) if any_cold and ages is not None else None
        caps, committed = self._commitments(k, proximity, commitments, broadcast)
        received = _Received(y_f, neighbours, others, ages, bounds, cold, caps, committed, pruned)
        if self._dual_loop:
            plan = self._solve_dual(eta, nu, received)
            self.v_prev = plan.v_cmd.copy()
        else:
            plan = self._solve_single(eta, nu, received)
        tau = plan.tau
        self.tau_prev = tau.copy()
        msg = Message(cfg.index, k, plan.y_plan, position_bound=self._position_margin)
        self._own_plan = msg
        return AgentStep(
            tau=tau,
            message=msg,
            v_cmd=plan.v_cmd,
            outer_stats=plan.outer_stats,
            inner_stats=plan.inner_stats,
            slack=float(plan.outer_stats.slack),
            n_ca_rows=int(plan.n_ca_rows),
            compute_time=time.perf_counter() - start,
            stale_neighbours=stale,
            plan_age=max(plan_age, others_age),
            leader_age=leader_age,
            safety_action=int(plan.action),
            tube_error=tube_error,
            broadcast_breach=plan.breach,
        )

    def _solve_single(self, eta: FloatArray, nu: FloatArray, got: _Received) -> _Planned:
        """Step 3 of the closed loop for scheme (c): the single loop plans tau."""
        assert self.single is not None
        res = self.single.solve(
            eta, nu, self.tau_prev, got.y_f, got.neighbours, got.others, ages=got.ages,
            position_bounds=got.bounds,
        )  # fmt: skip
        return _Planned(
            res.tau, res.y_plan, np.full(5, np.nan), res.stats, None, res.n_ca_rows, res.safety
        )

    def _solve_dual(self, eta: FloatArray, nu: FloatArray, got: _Received) -> _Planned:
        """Step 3 of the closed loop for schemes (a), (b): the outer loop plans the velocity,
        the inner loop the force that tracks it."""
        assert self.outer is not None and self.inner is not None
        out = self.outer.solve(
            eta, self.v_prev, got.y_f, got.neighbours, got.others, ages=got.ages,
            position_bounds=got.bounds, cold=got.cold, caps=got.caps, broadcast=got.broadcast,
            pruned=got.pruned,
        )  # fmt: skip
        n_inner = self.inner.settings.Np
        # docs/decisions.md "Outer loop": nu(k+l|k) tracks v(k+l-1|k).
        v_plan = out.v_plan
        if v_plan.shape[0] >= n_inner:
            v_ref = v_plan[:n_inner]
        else:
            v_ref = np.vstack([v_plan, np.repeat(v_plan[-1:], n_inner - v_plan.shape[0], 0)])
        # the inner loop copies the estimate at once: a view is enough
        tau_d_hat = self._no_estimate if self.observer is None else self.observer.tau_d_hat_view
        inn = self.inner.solve(nu, self.tau_prev, tau_d_hat, v_ref)
        return _Planned(
            inn.tau,
            out.y_plan,
            out.v_cmd,
            out.stats,
            inn.stats,
            out.n_ca_rows,
            out.safety,
            out.broadcast_breach,
        )

    def _stopped_step(self, k: int, eta: FloatArray, start: float) -> AgentStep:
        """No force; the sensed pose broadcast as a constant, inactive plan."""
        horizon = self._horizon()
        plan = np.repeat(np.asarray(eta, dtype=float)[None, :], horizon, axis=0)
        return AgentStep(
            tau=np.zeros(5),
            message=Message(sender=self.config.index, stamp=k, y_plan=plan, active=False),
            v_cmd=np.full(5, np.nan),
            outer_stats=None,
            inner_stats=None,
            slack=0.0,
            n_ca_rows=0,
            compute_time=time.perf_counter() - start,
            stale_neighbours=(),
            plan_age=0,
            leader_age=NO_LEADER_PLAN,
        )

    def _loops(self) -> tuple[OuterLoop | InnerLoop | SingleLoop, ...]:
        if self._dual_loop:
            assert self.outer is not None and self.inner is not None
            return (self.outer, self.inner)
        assert self.single is not None
        return (self.single,)

    def flight(self) -> Flight | None:
        """The last step's plan, the loops' memories and the force schedule (None: the
        vehicle is stopped or has not planned). Copies; the simulator never calls it."""
        if self.stopped or self._own_plan is None:
            return None
        loops = tuple(loop.memory() for loop in self._loops())
        forces = loops[-1].input_plan
        if forces is None:
            return None
        return Flight(self._own_plan, loops, forces[1:])

    def resume(self, k: int, flight: Flight, tau_applied: FloatArray) -> None:
        """Before period k, when the steps after ``flight``'s period s were not applied:
        the plant got ``flight.schedule`` since (``tau_applied`` in period k-1), so the
        vehicle goes on as if it had replanned in every period since s by replaying that
        plan (the fallback of every loop): the loops' memories, the own plan (its tube
        error, A1, and the commitment, A4, of docs/safety.md) and the previous moves become
        those of the plan of s shifted to period k-1."""
        if self.stopped:
            return
        steps = k - 1 - flight.message.stamp
        if steps < 0:
            raise ValueError(f"flight: expected a plan of a period before {k - 1}, got {steps}")
        for loop, memory in zip(self._loops(), flight.loops, strict=True):
            loop.restore(memory, steps)
        msg = flight.message
        y_plan = shift_plan(msg.y_plan, steps, "hold")
        self._own_plan = Message(msg.sender, k - 1, y_plan, msg.active, msg.position_bound)
        velocities = flight.loops[0].input_plan
        if self._dual_loop and velocities is not None:
            self.v_prev = velocities[min(steps, velocities.shape[0] - 1)].copy()
        self.tau_prev = np.array(tau_applied, dtype=float)

    def _horizon(self) -> int:
        """Length Np of the broadcast plans (the outer or single loop's horizon)."""
        loop = self.outer if self._dual_loop else self.single
        assert loop is not None
        return int(loop.settings.Np)
