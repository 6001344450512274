"""The world of a fleet run: plant, sensors, disturbances and the message exchange.

``auvdmpc fleet`` runs the closed loop of :mod:`auvdmpc.sim.closed_loop` with every
vehicle's agent in its own process (:mod:`auvdmpc.fleet.node`). The world keeps what the
simulator keeps outside the agents (the true plant, sensors, current, actuator faults,
the :class:`auvdmpc.network.PlanExchange` with its link faults and proximity channel): it
is a :data:`auvdmpc.sim.closed_loop.ClosedLoopRun`, the simulator's own steps, with the
planning and the observers replaced by the exchange with the agents. Per period k it

0. applies the faults due at k and posts the leader's plan;
1. measures every vehicle and sends each agent its input frame: the measurement, the
   plant steps of period k-1 (its observers' input) and the plans it holds;
2. collects the output frames of period k (force, plan, solver logs, observer estimates
   of period k-1): ``lockstep`` waits for every live agent; ``realtime`` (its clock starts
   at the answers of period 0) waits until the period's deadline (``deadline_fraction`` of
   T_s / speed after the period started); an
   agent that missed it gets the next force of the schedule it sent with its last answer
   used (``MissPolicy.SCHEDULE``, docs/protocol.md "Deadline misses"), or its previous
   force held (``MissPolicy.HOLD``); counted;
3. integrates the plant with the forces (the simulator's actuators and RK4 plant) and
   logs the period exactly as the simulator does;
4. posts the plans into the exchange.

A vehicle whose agent is gone (its liveliness token vanished: crash, SIGKILL) is a stopped
vehicle (docs/faults.md): the world steps its own copy of that vehicle's agent, stopped,
which applies no force and broadcasts the sensed pose as an inactive plan, so the others
keep clear of it. An agent that comes back is used again from the next period.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from auvdmpc.agent import AgentStep
from auvdmpc.comm.codec import STAMP_MODULUS, DecodeError
from auvdmpc.comm.exchange import CommExchange
from auvdmpc.fleet.links import FleetLinks
from auvdmpc.fleet.protocol import (
    COMMITMENT_FIELDS,
    LEADER_SENDER,
    NO_DATA,
    STATS_FIELDS,
    DropReason,
    Frame,
    FrameFlag,
    FrameKind,
    Record,
    RecordFlag,
    RecordType,
    encode_frame,
)
from auvdmpc.log_codes import QpStatus, SafetyAction
from auvdmpc.mpc import SolveStats
from auvdmpc.mpc.qp import RELAXED_STATUS
from auvdmpc.network import LEADER, Commitment, Message, PlanExchange
from auvdmpc.sim.closed_loop import (
    ClosedLoopLogs,
    ClosedLoopRun,
    ClosedLoopSetup,
    promises,
    run_closed_loop,
)
from auvdmpc.sim.faults import first_period_at

FloatArray = NDArray[np.float64]


class Mode(StrEnum):
    """How the world keeps time."""

    LOCKSTEP = "lockstep"
    """Wait for every live agent each period (reproduces ``auvdmpc run``)."""
    REALTIME = "realtime"
    """The world's clock runs at ``speed`` times real time; it never waits past a deadline."""


class MissPolicy(StrEnum):
    """What the plant of a vehicle gets in a period its agent did not answer in time."""

    SCHEDULE = "schedule"
    """The next force of the schedule sent with the last answer used: the vehicle flies
    that answer's plan on, which its neighbours hold (docs/protocol.md "Deadline misses")."""
    HOLD = "hold"
    """The previous force, held (the behaviour before the schedule)."""


class FleetOptions(NamedTuple):
    """How ``auvdmpc fleet`` runs (validated by :func:`validate_options`)."""

    mode: Mode = Mode.LOCKSTEP
    speed: float = 1.0
    deadline_fraction: float = 0.8
    """Share of the (scaled) period an agent has to answer in real time."""
    kill: tuple[tuple[int, float], ...] = ()
    """(0-based vehicle, time [s]): SIGKILL that agent when the period at that time starts."""
    restart: tuple[tuple[int, float], ...] = ()
    """(0-based vehicle, time [s]): start that agent again."""
    startup_timeout: float = 300.0
    """Longest wait for the agents to come up [s]."""
    answer_timeout: float = 60.0
    """Lockstep (and period 0 in real time): longest wait for one agent's output before it
    counts as missed [s]."""
    on_miss: MissPolicy = MissPolicy.SCHEDULE
    """The force of a vehicle whose agent missed a period."""


def validate_options(opts: FleetOptions, n_auv: int) -> FleetOptions:
    """``opts`` if valid.

    Raises
    ------
    ValueError
        Naming the option, the value and what was expected.
    """
    if not (math.isfinite(opts.speed) and opts.speed > 0):
        raise ValueError(f"speed: expected a factor > 0, got {opts.speed!r}")
    if not opts.startup_timeout > 0 or not opts.answer_timeout > 0:
        raise ValueError(
            f"startup_timeout, answer_timeout: expected times > 0 s, "
            f"got {opts.startup_timeout!r}, {opts.answer_timeout!r}"
        )
    try:
        opts = opts._replace(on_miss=MissPolicy(opts.on_miss))
    except ValueError:
        policies = [m.value for m in MissPolicy]
        raise ValueError(f"on_miss: expected one of {policies}, got {opts.on_miss!r}") from None
    if not 0 < opts.deadline_fraction <= 1:
        raise ValueError(f"deadline_fraction: expected (0, 1], got {opts.deadline_fraction!r}")
    for name, events in (("kill", opts.kill), ("restart", opts.restart)):
        for auv, t in events:
            if not 0 <= auv < n_auv or not t >= 0:
                raise ValueError(
                    f"{name}: expected AUV 1..{n_auv} at a time >= 0, got {auv + 1}@{t}"
                )
    return opts


@dataclass
class _Period:
    """The arrays one period passes between its steps."""

    meas_eta: FloatArray
    meas_nu: FloatArray
    samples: FloatArray | None
    """(n_sub, N, 10): pose and observer velocity at every plant step of the last period."""
    initial: FloatArray | None = None
    """(N, 10): the measurement the observers start from (period 0 only)."""
    margins: FloatArray | None = None
    """(N,): each vehicle's position bound for its collision rows (navigation on)."""
    applied: FloatArray | None = None
    """(N, 5): the forces commanded in the last period (None in period 0)."""
    used: tuple[int, ...] = ()
    """Per vehicle, the last period whose answer was used (-1: none)."""


def _plan_record(msg: Message, flags: RecordFlag, frame: bytes | None) -> Record:
    """A held plan: the codec frame it was decoded from (CODED), else its float64 values."""
    if msg.active:
        flags |= RecordFlag.ACTIVE
    sender = LEADER_SENDER if msg.sender == LEADER else msg.sender
    if frame is not None:
        return Record(RecordType.CODED, NO_DATA, sender, msg.stamp, flags, frame)
    return Record(RecordType.PLAN, msg.y_plan, sender, msg.stamp, flags)


def _held_frame(ex: PlanExchange, i: int, j: int) -> bytes | None:
    return ex.received_frame(i, j) if isinstance(ex, CommExchange) else None


def input_frame(
    setup: ClosedLoopSetup, k: int, i: int, per: _Period, candidates: Any, final: bool = False
) -> Frame:
    """Vehicle i's input frame of period k (measurement, last period's steps, plans heard)."""
    ex: PlanExchange = setup.exchange
    records: list[Record] = []
    if per.samples is not None:
        records.append(Record(RecordType.SAMPLES, per.samples[:, i], i, k - 1))
    if per.applied is not None:
        records.append(Record(RecordType.APPLIED, per.applied[i : i + 1], i, per.used[i]))
    if final:
        return Frame(FrameKind.INPUT, i, k, tuple(records), time.monotonic_ns(), FrameFlag.FINAL)
    if per.initial is not None:
        records.append(Record(RecordType.INITIAL, per.initial[i], i, k))
    if per.margins is not None:
        records.append(Record(RecordType.MARGIN, per.margins[i : i + 1], i, k))
    records.append(
        Record(RecordType.MEASUREMENT, np.concatenate([per.meas_eta[i], per.meas_nu[i]]), i, k)
    )
    cfg = setup.agents[i].config
    heard: list[Message] = []
    if cfg.hears_leader and (leader := ex.received(i, LEADER)) is not None:
        records.append(_plan_record(leader, RecordFlag.LEADER, _held_frame(ex, i, LEADER)))
        heard.append(leader)
    plans: dict[int, RecordFlag] = {}
    for j in cfg.neighbours:
        plans[j] = RecordFlag.NEIGHBOUR
    for j in candidates[i]:
        plans[int(j)] = plans.get(int(j), RecordFlag.NONE) | RecordFlag.NEAR
    # the proximity candidates in the exchange's order (the order of (26)'s rows), then the
    # other neighbours (the agent orders those by its own neighbour list)
    near = [int(j) for j in candidates[i]]
    order = [*near, *(j for j in cfg.neighbours if j not in near)]
    near_heard: list[Message] = []
    for j in order:
        msg = ex.received(i, j)
        flags = plans[j]
        if msg is None and flags & RecordFlag.NEAR:
            msg = ex.proximity_plan(i, j)  # a launch pose: collision avoidance only
            flags = RecordFlag.NEAR
        if msg is not None:
            records.append(_plan_record(msg, flags, _held_frame(ex, i, j)))
            heard.append(msg)
            if flags & RecordFlag.NEAR:
                near_heard.append(msg)
    if any(m.position_bound != 0.0 for m in heard):
        bounds = np.array([[m.position_bound for m in heard]])
        records.append(Record(RecordType.BOUNDS, bounds, i, k))
    records += _commitment_records(setup, k, i, near_heard)
    return Frame(FrameKind.INPUT, i, k, tuple(records), time.monotonic_ns())


def _commitment_records(
    setup: ClosedLoopSetup, k: int, i: int, near: list[Message]
) -> list[Record]:
    """The simulator's further arguments of ``Agent.step`` (``promises``): per proximity
    plan its sender's broadcast commitment (COMMITMENTS, LINKS) and vehicle i's own last
    broadcast with its box (BROADCAST)."""
    records: list[Record] = []
    commitments, reference = promises(setup, k, i, near)
    if commitments is not None and any(c is not None for c in commitments):
        rows = [_commitment_row(m.sender, c) for m, c in zip(near, commitments, strict=True)]
        records.append(Record(RecordType.COMMITMENTS, np.array(rows), i, k))
        links = [a for c in commitments if c is not None for a in c.links]
        if links:
            records.append(Record(RecordType.LINKS, np.array(links, float)[:, None], i, k))
    if reference is not None:
        r, msg = reference, reference.message
        box = np.array([[r.delta, r.growth, float(r.hold), r.reserve, float(r.flat)]])
        data = np.concatenate([box, msg.y_plan])
        records.append(Record(RecordType.BROADCAST, data, i, msg.stamp))
    return records


def _commitment_row(sender: int, c: Commitment | None) -> list[float]:
    """A COMMITMENTS row (``COMMITMENT_FIELDS``; every column but the sender 0 if unknown)."""
    got: dict[str, float] = {"sender": sender}
    if c is not None:
        got |= {"known": 1.0, "width": c.width, "delta": c.delta, "growth": c.growth}
        got |= {"in_box": float(c.in_box), "links": len(c.links), "flat": c.flat}
    return [float(got.get(name, 0.0)) for name in COMMITMENT_FIELDS]


def _solve_stats(row: FloatArray, at: int) -> SolveStats | None:
    """A loop's statistics from its five STATS columns (None: that loop did not run)."""
    if row[at] == 0:
        return None
    code = row[at + 3]
    return SolveStats(
        status=RELAXED_STATUS if code == QpStatus.RELAXED else "remote",
        iterations=int(row[at + 2]),
        solve_time=float(row[at + 1]),
        active_set_size=int(row[at + 4]),
        slack=0.0,
        fallback=code == QpStatus.FALLBACK,
    )


#: The QP status codes an output frame may report for a loop that ran.
_QP_STATUSES = frozenset(float(s) for s in (QpStatus.FALLBACK, QpStatus.SOLVED, QpStatus.RELAXED))


#: The safety actions an output frame may report (as the floats of its STATS record).
_SAFETY_ACTIONS = frozenset(float(a) for a in SafetyAction)


def step_of(frame: Frame, horizon: int) -> AgentStep | None:
    """The AgentStep an output frame reports (None for a malformed one)."""
    rec = {r.type: r for r in frame.records}
    force, plan, stats = (
        rec.get(RecordType.FORCE),
        rec.get(RecordType.PLAN),
        rec.get(RecordType.STATS),
    )
    if force is None or plan is None or stats is None:
        return None
    if force.data.shape != (1, 5) or plan.data.shape != (horizon, 5):
        return None
    if stats.data.shape != (1, len(STATS_FIELDS)) or plan.sender != frame.vehicle:
        return None
    row = stats.data[0]
    f = {name: float(row[n]) for n, name in enumerate(STATS_FIELDS)}
    if f["safety_action"] not in _SAFETY_ACTIONS:
        return None  # not a code result.nc can log (NaN, a fraction, out of range)
    for loop in ("outer", "inner"):
        if f[f"{loop}_present"] and f[f"{loop}_qp_status"] not in _QP_STATUSES:
            return None  # likewise
    vel = rec.get(RecordType.VELOCITY)
    stale = rec.get(RecordType.STALE)
    return AgentStep(
        tau=force.data[0].copy(),
        message=Message(
            sender=frame.vehicle,
            stamp=frame.period,
            y_plan=plan.data,
            active=bool(plan.flags & RecordFlag.ACTIVE),
            position_bound=f["position_bound"],
        ),
        v_cmd=vel.data[0].copy()
        if vel is not None and vel.data.shape == (1, 5)
        else np.full(5, np.nan),
        outer_stats=_solve_stats(row, 0),
        inner_stats=_solve_stats(row, 5),
        slack=f["slack"],
        n_ca_rows=int(f["n_ca_rows"]),
        compute_time=f["compute_time"],
        stale_neighbours=() if stale is None else tuple(int(x) for x in stale.data[0]),
        plan_age=int(f["plan_age"]),
        leader_age=int(f["leader_age"]),
        safety_action=int(f["safety_action"]),
        tube_error=f["tube_error"] if f["tube_error"] >= 0.0 else float("nan"),
        broadcast_breach=f["broadcast_breach"] if f["broadcast_breach"] >= 0.0 else math.nan,
    )


def _schedule_of(frame: Frame) -> FloatArray | None:
    """An output frame's force schedule (None: absent, or not n x 5 rows)."""
    rec = next((r for r in frame.records if r.type == RecordType.SCHEDULE), None)
    if rec is None or rec.data.ndim != 2 or rec.data.shape[1] != 5 or not rec.data.shape[0]:
        return None
    return rec.data


class _Estimates:
    """Observer estimates that arrive one period late, written into the logs."""

    def __init__(self, logs: ClosedLoopLogs, n_obs: int, active: int) -> None:
        self.rows: dict[int, tuple[int, int]] = {}
        self._hat_all = logs.arrays["tau_d_hat_all"]
        self._hat = logs.arrays["tau_d_hat"]
        self._n_obs = n_obs
        self._active = active

    def write(self, frame: Frame) -> None:
        for rec in frame.records:
            if rec.type != RecordType.ESTIMATES or rec.stamp not in self.rows:
                continue
            r0, r1 = self.rows[rec.stamp]
            if rec.data.shape != (self._n_obs * (r1 - r0), 5):
                continue
            est = rec.data.reshape(self._n_obs, r1 - r0, 5)
            self._hat_all[:, r0:r1, frame.vehicle] = est
            if self._active >= 0:
                self._hat[r0:r1, frame.vehicle] = est[self._active]

    def hold_missing(self, n_rows: int) -> list[int]:
        """Log an estimate that never arrived (missed deadline, agent gone) as the last one
        received (the observers start at 0); returns the rows held per vehicle."""
        hat_all = self._hat_all[:, :n_rows]
        held = []
        for v in range(hat_all.shape[2]):
            missing = np.isnan(hat_all[:, :, v]).any(axis=(0, 2))
            held.append(int(missing.sum()))
            last = np.zeros((self._n_obs, 5))
            for r in np.flatnonzero(missing):
                if r > 0:
                    last = hat_all[:, r - 1, v]
                hat_all[:, r, v] = last
                if self._active >= 0:
                    self._hat[r, v] = last[self._active]
        return held


class World(ClosedLoopRun):
    """One fleet run's closed loop: the simulator's steps, with the planning (steps 1-3)
    done by the agent processes and the observers run on board (module docstring)."""

    def __init__(self, setup: ClosedLoopSetup, links: FleetLinks, opts: FleetOptions) -> None:
        if setup.sink is not None:
            raise ValueError("setup.sink: a fleet run keeps its logs in memory (no streaming)")
        super().__init__(setup)
        self.links = links
        self.opts = opts
        self.n = len(setup.agents)
        self.Ts = setup.controller_period
        # no observer runs here: the logged estimates are the agents', NaN until they arrive
        self.est.fill(np.nan)
        self.estimates = _Estimates(self.logs, self.n_obs, self.active)
        self.samples: FloatArray | None = None
        self._initial: FloatArray | None = None
        self._kills: dict[int, list[int]] = {}
        for auv, t in opts.kill:
            self._kills.setdefault(first_period_at(t, self.Ts), []).append(auv)
        self._restarts: dict[int, list[int]] = {}
        for auv, t in opts.restart:
            self._restarts.setdefault(first_period_at(t, self.Ts), []).append(auv)
        self._was_alive = [True] * self.n
        self._used = [-1] * self.n
        """Per vehicle, the last period whose answer (or stopped step) was used."""
        self._schedules: list[FloatArray | None] = [None] * self.n
        """Per vehicle, the force schedule of that answer (SCHEDULE, rows k+1, k+2, ...)."""
        self._t0 = 0.0

    def run(self) -> ClosedLoopLogs:
        """Every period, then the final observer estimates; never raises for a divergence."""
        return run_closed_loop(self.setup, self)

    # -- the simulator's steps, as the world does them -------------------------------------

    def reset_observers(self, meas_eta: FloatArray, meas_nu: FloatArray) -> None:
        """The observers are the agents': they start from this, sent with period 0."""
        self._initial = np.concatenate([meas_eta, meas_nu], axis=1)

    def period(self, k: int) -> None:
        self._lifecycle(k)
        super().period(k)

    def plan(self, k: int, kb: int) -> list[Message]:
        """1-3: inputs out to the agents, outputs in; the forces and plans of period k."""
        s, links, opts = self.setup, self.links, self.opts
        c0 = time.perf_counter()
        meas_eta, meas_nu, candidates = self.sense(k, kb)
        nav = s.navigation
        margins = None if nav is None else np.asarray(nav.position_bound(), dtype=float)
        applied = None if k == 0 else self.tau.copy()
        per = _Period(
            meas_eta, meas_nu, self.samples, self._initial, margins, applied, tuple(self._used)
        )
        self._initial = None
        deadline = None
        # real time: the clock starts at the answers of period 0 (every vehicle waits at
        # its start for its first plan: docs/protocol.md "Deadline misses")
        if opts.mode == Mode.REALTIME and k > 0:
            start = self._t0 + k * self.Ts / opts.speed
            if (wait := start - time.monotonic()) > 0:
                time.sleep(wait)
            deadline = max(start, time.monotonic()) + opts.deadline_fraction * self.Ts / opts.speed
        live = {i for i in range(self.n) if links.alive[i]}
        for i in sorted(live):
            links.send_input(i, encode_frame(input_frame(s, k, i, per, candidates)))
        replies = links.collect(k, live, deadline, opts.answer_timeout)
        if k == 0:
            self._t0 = time.monotonic()
        # for outside readers only: after the answers, so it never delays the agents
        links.publish_ros(k * self.Ts, meas_eta, meas_nu)
        messages = [m for i in range(self.n) if (m := self._use(k, kb, i, replies.get(i), per))]
        self.logs.controller_time += time.perf_counter() - c0
        return messages

    def _use(self, k: int, kb: int, i: int, frame: Frame | None, per: _Period) -> Message | None:
        """Vehicle i's answer of period k (or its stopped copy's); None: missed, force held."""
        links = self.links
        step = None if frame is None else step_of(frame, self.setup.horizon)
        if frame is not None:
            self.estimates.write(frame)
        if step is not None and frame is not None and not self._offer(frame, step):
            links.drops.drop("output", DropReason.GARBAGE)
            step = None
        schedule = None if step is None or frame is None else _schedule_of(frame)
        if step is None and not links.alive[i]:
            step = self._stopped_step(k, i, per)
        if step is None:  # alive but missed the deadline
            links.records[i].deadline_misses += 1
            self._missed(k, i)
            return None
        if frame is not None:
            links.records[i].answered += 1
        self._used[i] = k
        self._schedules[i] = schedule
        self.record_step(kb, i, step)
        return step.message

    def _missed(self, k: int, i: int) -> None:
        """Vehicle i's force in a period its agent missed: the schedule's force of period k
        (its last row past its end, counted), else the previous force stays (HOLD, no
        schedule). Its newest plan stays the one the others hold (docs/protocol.md
        "Deadline misses")."""
        schedule = self._schedules[i]
        if self.opts.on_miss != MissPolicy.SCHEDULE or schedule is None:
            return
        lag = k - self._used[i] - 1
        record = self.links.records[i]
        record.scheduled_periods += 1
        if lag >= len(schedule):
            record.schedule_exhausted += 1
        self.tau[i] = schedule[min(lag, len(schedule) - 1)]

    def observe(self, k: int) -> None:
        """4: what the agents' observers will run on (they run on board, next period)."""
        s = self.setup
        o0 = time.perf_counter()
        eta_seq, nu_seq = self.traj_eta[:-1], self.traj_nu[:-1]
        obs_in = nu_seq if s.sensors is None else s.sensors.measure_fine(nu_seq)
        if s.navigation is not None:  # the observers read the plant-rate estimate
            obs_in, eta_seq = s.navigation.after_plant(k, self.tau, self.traj_eta, self.traj_nu)
        self.samples = np.concatenate([eta_seq, obs_in], axis=2)
        self.logs.observer_time += time.perf_counter() - o0

    def log_samples(self, k: int, applied: FloatArray) -> None:
        r0 = self.logs.samples_done
        super().log_samples(k, applied)
        if self.logs.samples_done > r0:
            self.estimates.rows[k] = (r0, self.logs.samples_done)

    def finish(self, wall_start: float) -> None:
        self._final_estimates()
        for i, rows in enumerate(self.estimates.hold_missing(self.logs.samples_done)):
            self.links.records[i].estimates_held = rows
        super().finish(wall_start)

    # -- what only the world does ----------------------------------------------------------
    def _offer(self, frame: Frame, step: AgentStep) -> bool:
        """On a coded link, hand the agent's own codec frame of its plan to the channel;
        False if it is missing or is not that plan's (sender, period, activity, positions
        within the frame's bound)."""
        ex = self.setup.exchange
        if not isinstance(ex, CommExchange) or ex.codec is None:
            return True
        coded = next((r for r in frame.records if r.type == RecordType.CODED), None)
        if coded is None:
            return False
        msg = step.message
        got = ex.codec.decode(coded.raw)
        if isinstance(got, DecodeError) or (got.sender, got.active) != (msg.sender, msg.active):
            return False
        if got.stamp_mod != msg.stamp % STAMP_MODULUS:
            return False
        error = np.sqrt(((got.y_plan[:, :3] - msg.y_plan[:, :3]) ** 2).sum(axis=1)).max()
        if not error <= got.bound * (1.0 + 1e-9) + 1e-12:
            return False
        ex.offer_frame(msg.stamp, coded.raw, got)
        return True

    def _stopped_step(self, k: int, i: int, per: _Period) -> AgentStep:
        """The world's copy of vehicle i's agent, stopped (its own agent is gone)."""
        proxy = self.setup.agents[i]
        if not proxy.stopped:
            proxy.stop()
        self.links.records[i].stopped_periods += 1
        return proxy.step(k, per.meas_eta[i], per.meas_nu[i], None, [], [])

    def _lifecycle(self, k: int) -> None:
        """Kills and restarts due at k; agents lost or joined since the last period."""
        links = self.links
        for i in self._kills.get(k, []):
            links.kill(i)
            links.wait_alive([i], self.opts.startup_timeout, state=False)
        restarts = self._restarts.get(k, [])
        for i in restarts:
            links.spawn(i)
        if restarts and self.opts.mode == Mode.LOCKSTEP:
            links.wait_alive(restarts, self.opts.startup_timeout)
        t = k * self.Ts
        for i in range(self.n):
            if links.alive[i] != self._was_alive[i]:
                links.records[i].events.append(("joined" if links.alive[i] else "lost", t))
                self._was_alive[i] = links.alive[i]

    def _final_estimates(self) -> None:
        """The observers' estimates over the last period (sent with a FINAL input)."""
        k = self.logs.periods_done
        live = {i for i in range(self.n) if self.links.alive[i]}
        if self.samples is None or not live:
            return
        per = _Period(
            self.eta, self.nu, self.samples, applied=self.tau.copy(), used=tuple(self._used)
        )
        for i in sorted(live):
            self.links.send_input(i, encode_frame(input_frame(self.setup, k, i, per, None, True)))
        lockstep = self.opts.mode == Mode.LOCKSTEP
        wait = self.opts.answer_timeout if lockstep else self.Ts / self.opts.speed
        for frame in self.links.collect(k, live, time.monotonic() + wait, wait).values():
            self.estimates.write(frame)
