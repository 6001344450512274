"""One vehicle's on-board stack as a process: ``auvdmpc agent SCENARIO --auv I``.

The stack is the simulator's own :class:`auvdmpc.agent.Agent` of vehicle I, built by
:func:`auvdmpc.sim.build.build_setup` (no second implementation), with its observers in
an :class:`auvdmpc.observers.bank.ObserverBank` of one vehicle (the same kernels as the
fleet's bank). Per input frame of period k (docs/protocol.md) it

1. runs its observers over the plant steps of period k-1 with the force the world
   commanded then (APPLIED; the simulator's step 2), and keeps the estimates at the
   logged steps;
2. after periods whose answers the world did not use (missed deadlines), goes on from
   the plan the vehicle flew meanwhile (:meth:`auvdmpc.agent.Agent.resume`);
3. applies the scenario's faults due at k to itself (stops, told degradations, injected
   QP failures: :class:`auvdmpc.sim.faults.FaultSchedule`);
4. steps the agent on its measurement and the plans it heard (step 3);
5. answers with its force, its force schedule for the periods it may miss, plan, logs
   (an output frame) and publishes its force and plan as ROS 2 topics (``.../wrench``,
   ``.../plan``).

It exits when the world's liveliness token disappears (the world finished, or crashed:
its TCP link closes), and gives up when no world appears within the start-up timeout.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from auvdmpc.agent import Agent, AgentStep, Flight
from auvdmpc.comm.codec import SENDER_LEADER, STAMP_MODULUS, DecodeError, PlanCodec
from auvdmpc.comm.exchange import CommExchange
from auvdmpc.config import Scenario
from auvdmpc.fleet.protocol import (
    COMMITMENT_FIELDS,
    LEADER_SENDER,
    NO_BREACH,
    NO_DATA,
    NO_TUBE_ERROR,
    STATS_FIELDS,
    DropCounter,
    DropReason,
    Frame,
    FrameFlag,
    FrameKind,
    Record,
    RecordFlag,
    RecordType,
    decode_frame,
    encode_frame,
    encode_plan,
    encode_wrench,
    vehicle_key,
    world_key,
)
from auvdmpc.fleet.session import open_session
from auvdmpc.mpc import SolveStats
from auvdmpc.mpc.qp import qp_status_code
from auvdmpc.network import LEADER, BroadcastBox, Commitment, Message
from auvdmpc.observers.bank import ObserverBank
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import ClosedLoopSetup
from auvdmpc.sim.faults import FaultSchedule

FloatArray = NDArray[np.float64]

#: How often the agent's loop wakes without input to check that the world is alive [s].
POLL_S = 0.2
#: Periods an agent keeps its steps' flights for (a miss streak longer than this, which
#: outlasts every force schedule, resumes without them).
FLIGHTS_KEPT = 64


class AgentExit(NamedTuple):
    """How an agent process ended."""

    world_seen: bool
    periods: int
    """Controller periods stepped."""
    drops: dict[str, int]


@dataclass
class OnBoard:
    """One vehicle's agent, observers and fault schedule, driven by input frames."""

    setup: ClosedLoopSetup
    index: int
    ros_topics: bool = True
    drops: DropCounter = field(default_factory=DropCounter)
    periods: int = 0

    def __post_init__(self) -> None:
        s = self.setup
        self.agent: Agent = s.agents[self.index]
        self.faults: FaultSchedule | None = s.faults
        self.n_sub = round(s.controller_period / s.plant_step)
        self.bank = ObserverBank([self.agent.observers])
        self.n_obs = len(s.observer_names)
        self._est = np.zeros((self.n_obs, self.n_sub + 1, 1, 5))
        self._tau_cmd = np.zeros((1, 5))
        self._last_k: int | None = None
        self._faults_done = 0
        self._flights: dict[int, Flight] = {}
        self._ros: tuple[bytes, bytes] | None = None
        # on a coded link the plans travel as the codec's frames (docs/protocol.md)
        ex = s.exchange
        self.codec: PlanCodec | None = ex.codec if isinstance(ex, CommExchange) else None

    # -- one frame -----------------------------------------------------------------------
    def handle(self, frame: Frame, latency: float, control: bool = True) -> Frame | None:
        """The output frame for an input frame (None: nothing to answer).

        With ``control`` False (a frame the agent is too late for: a newer one is waiting)
        only the observers run, so their input stays continuous.
        """
        k = frame.period
        meas = _one(frame, RecordType.MEASUREMENT)
        applied = self._applied(frame)
        records: list[Record] = []
        if applied is not None:  # what the observers and the inner loop start from
            self._tau_cmd[0] = applied.data[0]
        if self._last_k is None:
            if meas is None:
                return None  # a rejoining agent starts at a frame with a measurement
            start = _one(frame, RecordType.INITIAL) or meas
            self.agent.reset_observers(start.data[0, :5], start.data[0, 5:])
        else:
            est = self._run_observers(frame)
            if est is not None:
                records.append(est)
        if not control:
            self._last_k = k
            return None
        if frame.flags & FrameFlag.FINAL or meas is None:
            self._last_k = k
            return self._output(k, records)
        heard = _heard(frame, self.agent, self.codec, self.setup.horizon)
        if heard is None:  # bad bounds, coded plans or commitments: refused, no force
            self.drops.drop("input", DropReason.GARBAGE)
            self._last_k = k
            return self._output(k, records)  # no force: the world counts a miss
        if applied is not None and applied.stamp != k - 1:
            flight = self._flights.get(applied.stamp)
            if flight is not None:  # the world flew that plan's schedule since
                self.agent.resume(k, flight, applied.data[0])
        self._begin_period(k)
        if (margin := _one(frame, RecordType.MARGIN)) is not None:
            self.agent.set_position_margin(float(margin.data[0, 0]))
        step = self.agent.step(k, meas.data[0, :5], meas.data[0, 5:], *heard)
        self._tau_cmd[0] = step.tau
        self._last_k = k
        self.periods += 1
        records += _step_records(self.index, step, latency)
        flight = self.agent.flight()
        if flight is not None:
            self._flights[k] = flight
            for old in [s for s in self._flights if s <= k - FLIGHTS_KEPT]:
                del self._flights[old]
            records.append(Record(RecordType.SCHEDULE, flight.schedule, self.index, k))
        if self.codec is not None:  # the frame this vehicle's modem sends
            msg = step.message
            coded = self.codec.encode(self.index, k, msg.y_plan, msg.active)
            flags = RecordFlag.ACTIVE if msg.active else RecordFlag.NONE
            records.append(Record(RecordType.CODED, NO_DATA, self.index, k, flags, coded))
        if self.ros_topics:
            self._ros = (
                encode_wrench(self.index, k * self.setup.controller_period, step.tau),
                encode_plan(
                    self.index, k * self.setup.controller_period,
                    self.setup.controller_period, step.message.y_plan,
                ),
            )  # fmt: skip
        return self._output(k, records)

    def _applied(self, frame: Frame) -> Record | None:
        """The frame's APPLIED record (None: absent, or malformed: not 1 x 5 with a stamp
        -1..k-1, then dropped and counted)."""
        rec = _one(frame, RecordType.APPLIED)
        if rec is None:
            return None
        if rec.data.shape != (1, 5) or not -1 <= rec.stamp < frame.period:
            self.drops.drop("input", DropReason.GARBAGE)
            return None
        return rec

    def _output(self, k: int, records: list[Record]) -> Frame:
        return Frame(FrameKind.OUTPUT, self.index, k, tuple(records), time.monotonic_ns())

    def _begin_period(self, k: int) -> None:
        """The faults due up to k, in order (a rejoining agent catches up on the ones it missed)."""
        if self.faults is None:
            return
        for p in range(self._faults_done, k + 1):
            self.faults.begin_period(p, self.setup.agents)
        self._faults_done = k + 1

    def _run_observers(self, frame: Frame) -> Record | None:
        """Observers over period k-1's plant steps (with the force commanded then)."""
        samples = _one(frame, RecordType.SAMPLES)
        if (
            samples is None
            or self.n_obs == 0
            or samples.stamp != self._last_k
            or samples.data.shape != (self.n_sub, 10)
        ):
            return None
        eta_seq = np.ascontiguousarray(samples.data[:, None, :5])
        nu_seq = np.ascontiguousarray(samples.data[:, None, 5:])
        self.bank.run(nu_seq, eta_seq, self._tau_cmd, self.setup.plant_step, self._est[:, 1:])
        rows = logged_steps(samples.stamp, self.n_sub, self.setup.log_every)
        logged = self._est[:, rows, 0].reshape(-1, 5).copy()
        self._est[:, 0] = self._est[:, -1]
        if logged.shape[0] == 0:
            return None
        return Record(RecordType.ESTIMATES, logged, self.index, samples.stamp)

    def ros_payloads(self) -> tuple[bytes, bytes] | None:
        """The last step's (wrench, plan) CDR payloads, once (None without a new step)."""
        out, self._ros = self._ros, None
        return out


def logged_steps(k: int, n_sub: int, log_every: int) -> range:
    """Plant steps of period k that are logged (every ``log_every``-th from step 0 of the run)."""
    first = (-(k * n_sub)) % log_every
    return range(first, n_sub, log_every)


def _one(frame: Frame, rtype: RecordType) -> Record | None:
    return next((r for r in frame.records if r.type == rtype), None)


def _bounds(frame: Frame, n_plans: int) -> FloatArray | None:
    """The declared position bounds of the frame's plans (None: malformed)."""
    rec = _one(frame, RecordType.BOUNDS)
    if rec is None:
        return np.zeros(n_plans)
    if rec.data.shape != (1, n_plans) or (rec.data < 0.0).any():
        return None
    return rec.data[0]


def _decoded(rec: Record, codec: PlanCodec | None) -> tuple[FloatArray, bool] | None:
    """(plan, active) of a PLAN record, or of a CODED one decoded (None: undecodable, or
    not the plan of its sender and period)."""
    if rec.type == RecordType.PLAN:
        return rec.data, bool(rec.flags & RecordFlag.ACTIVE)
    if codec is None:
        return None
    got = codec.decode(rec.raw)
    if isinstance(got, DecodeError) or got.stamp_mod != rec.stamp % STAMP_MODULUS:
        return None
    if got.sender != (SENDER_LEADER if rec.sender == LEADER_SENDER else rec.sender):
        return None
    return got.y_plan, got.active


class Heard(NamedTuple):
    """What an input frame hands ``Agent.step`` after the measurement, in its order."""

    leader: Message | None
    inbox: list[Message | None]
    """In the order of the agent's neighbours."""
    near: list[Message]
    """The proximity plans (NEAR records), in the frame's order."""
    commitments: list[Commitment | None]
    """Per proximity plan, its sender's broadcast commitment (COMMITMENTS, LINKS)."""
    broadcast: BroadcastBox | None
    """The vehicle's own last broadcast and its box (BROADCAST)."""


def _commitments(frame: Frame, near: list[Message]) -> list[Commitment | None] | None:
    """Per proximity plan, the commitment the COMMITMENTS and LINKS records give (all None
    without them; None: malformed, i.e. not one row per NEAR plan with its sender, flags
    not 0/1, a negative width, delta or growth, or links that are not the LINKS rows,
    integer ages 0..k)."""
    rec, links_rec = _one(frame, RecordType.COMMITMENTS), _one(frame, RecordType.LINKS)
    if rec is None:
        return [None] * len(near) if links_rec is None else None
    if rec.data.shape != (len(near), len(COMMITMENT_FIELDS)):
        return None
    links = np.zeros((0, 1)) if links_rec is None else links_rec.data
    if links.shape[1] != 1 or not _whole(links, 0, frame.period):
        return None
    ages = [int(a) for a in links.ravel()]
    out: list[Commitment | None] = []
    for msg, row in zip(near, rec.data, strict=True):
        f = dict(zip(COMMITMENT_FIELDS, row.tolist(), strict=True))
        if f["sender"] != msg.sender or f["known"] not in (0.0, 1.0) or min(row) < 0.0:
            return None
        if f["known"] == 0.0:
            if any(row[1:]):
                return None
            out.append(None)
            continue
        n = f["links"]
        if f["in_box"] not in (0.0, 1.0) or not _whole(np.array([n]), 0, len(ages)):
            return None
        if not _whole(np.array([f["flat"]]), 1, STAMP_MODULUS):
            return None
        mine, ages = tuple(ages[: int(n)]), ages[int(n) :]
        c = Commitment(f["width"], mine, f["delta"], f["growth"], f["in_box"] == 1.0)
        out.append(c._replace(flat=int(f["flat"])))
    return None if ages else out


def _whole(values: FloatArray, low: int, high: int) -> bool:
    """Whether every value is an integer in low..high."""
    return bool(((values == np.round(values)) & (values >= low) & (values <= high)).all())


def _broadcast(frame: Frame) -> BroadcastBox | None:
    """The BROADCAST record as ``Agent.step`` takes it (None: absent)."""
    rec = _one(frame, RecordType.BROADCAST)
    if rec is None:
        return None
    delta, growth, hold, reserve, flat = (float(x) for x in rec.data[0, :5])
    msg = Message(frame.vehicle, rec.stamp, rec.data[1:])
    return BroadcastBox(msg, delta, growth, int(hold), reserve, int(flat))


def _valid_broadcast(frame: Frame, horizon: int) -> bool:
    """Whether a BROADCAST record, if any, is the agent's own plan of Np samples of a
    period 0..k with a box delta_B, growth, a whole hold and a reserve >= 0 and whole flat
    leads 1..Np."""
    rec = _one(frame, RecordType.BROADCAST)
    if rec is None:
        return True
    box = rec.data[0]
    return (
        rec.data.shape == (1 + horizon, 5)
        and rec.sender == frame.vehicle
        and 0 <= rec.stamp <= frame.period
        and bool((box[:4] >= 0.0).all())
        and _whole(box[2:3], 0, STAMP_MODULUS)
        and _whole(box[4:5], 1, horizon)
    )


def _heard(frame: Frame, agent: Agent, codec: PlanCodec | None, horizon: int) -> Heard | None:
    """What ``Agent.step`` hears from a frame (None: its BOUNDS record does not match its
    plans, a CODED plan is bad, or a COMMITMENTS, LINKS or BROADCAST record is malformed)."""
    leader: Message | None = None
    by_sender: dict[int, Message] = {}
    near: list[Message] = []
    plans = [rec for rec in frame.records if rec.type in (RecordType.PLAN, RecordType.CODED)]
    bounds = _bounds(frame, len(plans))
    if bounds is None:
        return None
    for rec, bound in zip(plans, bounds, strict=True):
        decoded = _decoded(rec, codec)
        if decoded is None:
            return None
        y_plan, active = decoded
        if rec.flags & RecordFlag.LEADER and rec.sender == LEADER_SENDER:
            leader = Message(LEADER, rec.stamp, y_plan, active, float(bound))
            continue
        msg = Message(rec.sender, rec.stamp, y_plan, active, float(bound))
        if rec.flags & RecordFlag.NEIGHBOUR:
            by_sender[rec.sender] = msg
        if rec.flags & RecordFlag.NEAR:
            near.append(msg)
    inbox = [by_sender.get(j) for j in agent.config.neighbours]
    commitments = _commitments(frame, near)
    if commitments is None or not _valid_broadcast(frame, horizon):
        return None
    return Heard(leader, inbox, near, commitments, _broadcast(frame))


def _stats_row(stats: SolveStats | None) -> list[float]:
    """A loop's five STATS columns (present, time, iterations, QpStatus code, active set)."""
    if stats is None:
        return [0.0, 0.0, -1.0, 0.0, -1.0]
    status = float(qp_status_code(stats))
    return [1.0, stats.solve_time, stats.iterations, status, stats.active_set_size]


def _step_records(index: int, step: AgentStep, latency: float) -> list[Record]:
    msg = step.message
    flags = RecordFlag.ACTIVE if msg.active else RecordFlag.NONE
    stats = [
        *_stats_row(step.outer_stats),
        *_stats_row(step.inner_stats),
        step.slack,
        step.compute_time,
        step.n_ca_rows,
        step.plan_age,
        step.leader_age,
        time.process_time(),
        latency,
        step.safety_action,
        step.tube_error if np.isfinite(step.tube_error) else NO_TUBE_ERROR,
        msg.position_bound,
        step.broadcast_breach if np.isfinite(step.broadcast_breach) else NO_BREACH,
    ]
    assert len(stats) == len(STATS_FIELDS)
    out = [
        Record(RecordType.FORCE, step.tau, index, msg.stamp),
        Record(RecordType.PLAN, msg.y_plan, index, msg.stamp, flags),
        Record(RecordType.STATS, np.array(stats), index, msg.stamp),
    ]
    if np.isfinite(step.v_cmd).all():
        out.append(Record(RecordType.VELOCITY, step.v_cmd, index, msg.stamp))
    if step.stale_neighbours:
        out.append(
            Record(RecordType.STALE, np.array(step.stale_neighbours, float), index, msg.stamp)
        )
    return out


def build_onboard(
    scenario: Scenario, index: int, *, scheme: str | None, collision: bool | None
) -> OnBoard:
    """Vehicle ``index``'s stack from the simulator's set-up of ``scenario``.

    Raises
    ------
    ValueError
        For an index outside the fleet.
    """
    if not 0 <= index < scenario.n_auv:
        raise ValueError(f"auv: expected 1..{scenario.n_auv}, got {index + 1}")
    _warm_up(OnBoard(build_setup(scenario, scheme=scheme, collision=collision), index))
    return OnBoard(build_setup(scenario, scheme=scheme, collision=collision), index)


def _warm_up(onboard: OnBoard) -> None:
    """Two periods on a throwaway copy, so that the compiled kernels (observers, QPs) are
    loaded or compiled before the agent joins a run, not during its first deadline."""
    s, i = onboard.setup, onboard.index
    H = s.horizon
    meas = np.concatenate([s.eta0[i], s.nu0[i]])[None, :]
    # every neighbour 2 m away and near: the formation and collision-avoidance paths run too
    near = np.repeat(s.eta0[i : i + 1], H, axis=0) + np.array([2.0, 0.0, 0.0, 0.0, 0.0])
    heard = RecordFlag.NEIGHBOUR | RecordFlag.NEAR | RecordFlag.ACTIVE
    neighbours = onboard.agent.config.neighbours
    codec = onboard.codec
    for k in range(2):
        records = [
            Record(RecordType.MEASUREMENT, meas, i, k),
            Record(RecordType.PLAN, s.leader_grid[k + 1 : k + 1 + H], LEADER_SENDER, k,
                   RecordFlag.LEADER | RecordFlag.ACTIVE),
        ]  # fmt: skip
        for j in neighbours:  # on a coded link, the decoder's path too (period 0 has none)
            if codec is None or k == 0:
                records.append(Record(RecordType.PLAN, near, j, k - 1, heard))
            else:
                frame = codec.encode(j, k - 1, near)
                records.append(Record(RecordType.CODED, NO_DATA, j, k - 1, heard, frame))
        if k:
            records.append(Record(RecordType.SAMPLES, np.tile(meas, (onboard.n_sub, 1)), i, 0))
        onboard.handle(Frame(FrameKind.INPUT, i, k, tuple(records)), 0.0)


def serve(
    onboard: OnBoard,
    *,
    connect: str,
    fleet: str,
    startup_timeout: float = 30.0,
    on_ready: Callable[[], None] | None = None,
) -> AgentExit:
    """Run ``onboard`` against the world at ``connect`` until the world goes away."""
    i = onboard.index
    inbox: queue.SimpleQueue[tuple[bytes, int]] = queue.SimpleQueue()
    world: dict[str, bool] = {"seen": False, "gone": False}

    def on_input(sample: Any) -> None:
        inbox.put((sample.payload.to_bytes(), time.monotonic_ns()))

    def on_world(sample: Any) -> None:
        import zenoh

        if sample.kind == zenoh.SampleKind.PUT:
            world["seen"] = True
        else:
            world["gone"] = True

    start = time.monotonic()
    with open_session(connect=[connect]) as session:
        liveliness = session.liveliness()
        with (
            liveliness.declare_subscriber(world_key(fleet, "alive"), on_world, history=True),
            session.declare_subscriber(vehicle_key(fleet, i, "input"), on_input),
            session.declare_publisher(vehicle_key(fleet, i, "output"), express=True) as out_pub,
            session.declare_publisher(vehicle_key(fleet, i, "wrench")) as wrench_pub,
            session.declare_publisher(vehicle_key(fleet, i, "plan")) as plan_pub,
            liveliness.declare_token(vehicle_key(fleet, i, "alive")),
        ):
            if on_ready is not None:
                on_ready()
            while not world["gone"]:
                if not world["seen"] and time.monotonic() - start > startup_timeout:
                    break
                try:
                    batch = [inbox.get(timeout=POLL_S)]
                except queue.Empty:
                    continue
                while not inbox.empty():  # behind: step only on the newest input
                    batch.append(inbox.get())
                reply = None
                for n, (payload, received) in enumerate(batch):
                    frame = decode_frame(payload, FrameKind.INPUT, i, onboard.drops)
                    if frame is not None:
                        latency = max(0, received - frame.sent_ns) * 1e-9
                        reply = onboard.handle(frame, latency, control=n == len(batch) - 1)
                if reply is None:
                    continue
                out_pub.put(encode_frame(reply))
                ros = onboard.ros_payloads()
                if ros is not None:
                    wrench_pub.put(ros[0])
                    plan_pub.put(ros[1])
    return AgentExit(world["seen"], onboard.periods, dict(onboard.drops.counts))
