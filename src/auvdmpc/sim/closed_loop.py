"""The closed-loop formation system of Figure 2, period by period, for N vehicles.

Per controller period k (docs/decisions.md "Communication" and "Simulation"):

0. the faults due at k take effect (:class:`auvdmpc.sim.faults.FaultSchedule`), and the
   virtual leader broadcasts eta_r(k+1..k+Np);
1. every vehicle measures its state (with noise, or a held position fix, if configured);
2. its observer has run at the plant step over the previous period;
3. the outer loop plans the velocity using the neighbours' plans broadcast at k-1 (or the
   newest that arrived) and the inner loop plans tau (or the single loop plans tau,
   scheme c);
4. the true actuators turn the commanded tau into the applied one (degraded or stopped
   actuators, :class:`auvdmpc.sim.faults.Actuators`), which is held while the true plant
   is integrated over the period (RK4 substeps); the observers are fed the plant-rate
   measurements and the commanded tau (what the vehicle believes it applied);
5. the plans are broadcast (read by the others from period k+1, or later under faults).

The simulator owns the true plant; agents see only measurements and messages. Every log
array is preallocated, or, for a run whose logs would be large, a fixed block of periods
that is streamed to disk when full (:class:`ClosedLoopLogs`, ``sink``); timings of
controllers, plant, observers and logging are kept apart.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from auvdmpc.agent import Agent, AgentStep
from auvdmpc.comm.exchange import COUNTER_ARRAYS, CommExchange
from auvdmpc.log_codes import LoopSlot, QpStatus
from auvdmpc.mpc.qp import qp_status_code
from auvdmpc.mpc.safety import START_STAMP
from auvdmpc.network import LEADER, BroadcastBox, Commitment, Message, PlanExchange
from auvdmpc.observers.bank import ObserverBank
from auvdmpc.sim.faults import FaultSchedule, Sensors
from auvdmpc.sim.navigation import PERIOD_ARRAYS as NAV_PERIOD_ARRAYS
from auvdmpc.sim.navigation import NavigationLoop
from auvdmpc.sim.stop import StopReason, interrupt_flag
from auvdmpc.vehicle.model import kinematics_matrix

FloatArray = NDArray[np.float64]

#: Log arrays indexed by controller period (the others are indexed by logged sample).
PERIOD_ARRAYS = (
    "qp_time",
    "qp_iterations",
    "qp_status",
    "active_set",
    "slack",
    "controller_time",
    "n_ca_constraints",
    "stale_neighbours",
    "plan_age",
    "leader_age",
    "position_fix_age",
    *COUNTER_ARRAYS,
    *NAV_PERIOD_ARRAYS,
    "safety_backup",
    "tube_error",
    "plan",
)


#: Solve statistics logged per AUV and period: one per :class:`LoopSlot` (the ``loop`` dimension).
N_SLOTS = len(LoopSlot)

#: |theta| at which a run stops: J of eq. (3) is near-singular at pi/2.
MAX_PITCH = math.radians(80.0)


def launch_plan(eta: FloatArray, nu: FloatArray, Ts: float, horizon: int) -> FloatArray:
    """The plan of stamp :data:`START_STAMP` every vehicle knows of every other before the
    dive: y(l - 1), l = 1..Np, of the outer model (19) from the launch pose ``eta`` with
    the launch velocity ``nu`` held (the pose held, at rest). It is the plan the
    reachable radius of a first plan is measured from (the vehicle's moves start from
    ``nu``; docs/safety.md "Cold start")."""
    plan = np.repeat(np.asarray(eta, dtype=float)[None, :5], horizon, axis=0)
    if np.any(nu[:5]):
        for m in range(1, horizon):
            plan[m] = plan[m - 1] + Ts * (kinematics_matrix(plan[m - 1]) @ nu[:5])
    return plan


class SimulationAborted(RuntimeError):
    """The state left the model's range (NaN, |theta| near pi/2, ...); the run stops."""

    def __init__(self, message: str, stop: StopReason) -> None:
        super().__init__(message)
        self.stop = stop


class LogSink(Protocol):
    """Where a streamed run's logs go, block by block (:class:`auvdmpc.results.ResultStream`)."""

    block_periods: int
    """Controller periods held in memory before a block is appended."""

    def append(
        self, time: FloatArray, period: FloatArray, arrays: Mapping[str, NDArray[Any]]
    ) -> None:
        """Append logged samples ``time`` and periods ``period`` with their arrays."""
        ...


@dataclass
class ClosedLoopSetup:
    """Everything a closed-loop run is built from (see :mod:`auvdmpc.sim.build`)."""

    agents: list[Agent]
    plant: Any
    """``auvdmpc.sim.plant.Plant``: the true plant of every vehicle."""
    exchange: PlanExchange
    leader_grid: FloatArray
    """eta_r at every controller instant 0..n_periods+Np, shape (n_periods+Np+1, 5)."""
    reference_at: Callable[[FloatArray], FloatArray]
    """eta_r at arbitrary times (for logging), returns (len(t), 5)."""
    offsets: FloatArray
    """r_if per vehicle, (N, 5)."""
    eta0: FloatArray
    nu0: FloatArray
    duration: float
    controller_period: float
    plant_step: float
    log_every: int
    horizon: int
    """Outer (or single-loop) prediction horizon Np."""
    ca_radius: float
    """r_d: plans within this distance enter collision avoidance."""
    observer_names: list[str]
    sensors: Sensors | None = None
    """Sensor model (noise, position dropout); None = perfect measurements."""
    faults: FaultSchedule | None = None
    """Actuator faults and forced QP failures; None = none."""
    current: Callable[[FloatArray], FloatArray] | None = None
    """Earth-frame current at given times -> (len(t), 3); None = no current."""
    record_timings: bool = True
    """False: every wall-time log is 0, so equal runs give equal logs (output.timings)."""
    sink: LogSink | None = None
    """Stream the logs to this sink block by block instead of holding the whole run."""
    progress: Callable[[int, int], None] | None = None
    should_stop: Callable[[], bool] | None = field(default=None)
    navigation: NavigationLoop | None = None
    """Navigation filters (docs/navigation.md): the agents see their estimates; None = off."""
    safety: bool = False
    """Robust collision rows (docs/safety.md): log ``safety_backup`` and ``tube_error``."""
    log_plans: bool = False
    """Log every vehicle's plan of every period (``output.plans``: the variable ``plan``)."""


@dataclass
class ClosedLoopLogs:
    """Logs of one run (converted to a Dataset by :func:`trim`, or streamed to a sink).

    Without a sink ``arrays`` hold the whole run; with one they hold the current block of
    ``sink.block_periods`` periods, starting at sample ``row0`` and period ``period0``.
    """

    time: FloatArray
    period: FloatArray
    arrays: dict[str, NDArray[Any]]
    fill: dict[str, float]
    """Initial value of every array (restored after a streamed block)."""
    periods_done: int = 0
    samples_done: int = 0
    row0: int = 0
    period0: int = 0
    wall_time: float = 0.0
    controller_time: float = 0.0
    plant_time: float = 0.0
    observer_time: float = 0.0
    logging_time: float = 0.0
    complete: bool = False
    reason: str = ""
    """Why the run stopped early, for people (result.nc's ``reason``; empty when complete)."""
    stop: StopReason = StopReason.COMPLETED
    """Why the run ended, for code (:class:`auvdmpc.sim.stop.StopReason`)."""
    stale_events: int = 0
    counters: dict[str, int] = field(default_factory=dict)
    """Fault counters: messages lost and delivered, QP failures injected."""


def _allocate(
    setup: ClosedLoopSetup, n_periods: int, n_log: int, block_periods: int, block_rows: int
) -> ClosedLoopLogs:
    n = len(setup.agents)
    n_obs = len(setup.observer_names)
    nan = np.nan
    rows, periods = block_rows, block_periods
    spec: dict[str, tuple[tuple[int, ...], Any, float]] = {
        "eta": ((rows, n, 5), np.float64, nan),
        "nu": ((rows, n, 5), np.float64, nan),
        "tau": ((rows, n, 5), np.float64, nan),
        "tau_d": ((rows, n, 5), np.float64, nan),
        "tau_d_hat": ((rows, n, 5), np.float64, 0.0),
        "tau_d_hat_all": ((n_obs, rows, n, 5), np.float64, nan),
        "eta_ref": ((rows, 5), np.float64, nan),
        "eta_des": ((rows, n, 5), np.float64, nan),
        "v_cmd": ((rows, n, 5), np.float64, nan),
        "qp_time": ((periods, n, N_SLOTS), np.float64, nan),
        "qp_iterations": ((periods, n, N_SLOTS), np.int32, -1),
        "qp_status": ((periods, n, N_SLOTS), np.int8, QpStatus.NOT_RUN),
        "active_set": ((periods, n, N_SLOTS), np.int32, -1),
        "slack": ((periods, n), np.float64, nan),
        "controller_time": ((periods, n), np.float64, nan),
        "n_ca_constraints": ((periods, n), np.int32, 0),
        "stale_neighbours": ((periods, n), np.int16, 0),
        "plan_age": ((periods, n), np.int16, 0),
        "leader_age": ((periods, n), np.int16, 0),
        "position_fix_age": ((periods, n), np.int16, 0),
    }
    if setup.faults is not None:
        spec["tau_cmd"] = ((rows, n, 5), np.float64, nan)
    if isinstance(setup.exchange, CommExchange):  # the link's counters (docs/communication.md)
        spec.update({name: ((periods, n), dtype, 0) for name, dtype in COUNTER_ARRAYS.items()})
    if setup.navigation is not None:
        spec.update(setup.navigation.log_spec(rows, periods, n))
    if setup.safety:
        spec["safety_backup"] = ((periods, n), np.int8, 0)
        spec["tube_error"] = ((periods, n), np.float64, nan)
        ex = setup.exchange
        if isinstance(ex, CommExchange) and ex.settings.commitment > 0:
            spec["broadcast_breach"] = ((periods, n), np.float64, nan)
    if setup.log_plans:
        spec["plan"] = ((periods, n, setup.horizon, 5), np.float64, nan)
    dt_log = setup.plant_step * setup.log_every
    return ClosedLoopLogs(
        time=np.arange(n_log, dtype=np.float64) * dt_log,
        period=np.arange(n_periods, dtype=np.float64) * setup.controller_period,
        arrays={
            name: np.full(shape, value, dtype=dtype) for name, (shape, dtype, value) in spec.items()
        },
        fill={name: value for name, (_, _, value) in spec.items()},
    )


class _PeriodLogs(NamedTuple):
    """The per-period log arrays, bound once (they are refilled in place between blocks)."""

    qp_time: FloatArray
    qp_iterations: NDArray[np.int32]
    qp_status: NDArray[np.int8]
    active_set: NDArray[np.int32]
    slack: FloatArray
    controller_time: FloatArray
    n_ca_constraints: NDArray[np.int32]
    stale_neighbours: NDArray[np.int16]
    plan_age: NDArray[np.int16]
    leader_age: NDArray[np.int16]


def _record_safety(arrays: dict[str, NDArray[Any]], k: int, i: int, step: AgentStep) -> None:
    """The safety layer's action and tube check of one vehicle and period (its arrays are
    there only with the safety layer: ``setup.safety``)."""
    arrays["safety_backup"][k, i] = step.safety_action
    arrays["tube_error"][k, i] = step.tube_error
    if "broadcast_breach" in arrays:
        arrays["broadcast_breach"][k, i] = step.broadcast_breach


# The loop slots as plain ints: an enum member costs an attribute lookup
# through its class, per vehicle and period (BENCHMARKS.md "Side by side").
_OUTER, _INNER = int(LoopSlot.OUTER), int(LoopSlot.INNER)


def _record_stats(logs: _PeriodLogs, k: int, i: int, step: AgentStep, record_timings: bool) -> None:
    for loop, stats in ((_OUTER, step.outer_stats), (_INNER, step.inner_stats)):
        if stats is None:
            continue
        logs.qp_time[k, i, loop] = stats.solve_time if record_timings else 0.0
        logs.qp_iterations[k, i, loop] = stats.iterations
        logs.qp_status[k, i, loop] = qp_status_code(stats)
        logs.active_set[k, i, loop] = stats.active_set_size
    logs.slack[k, i] = step.slack
    logs.controller_time[k, i] = step.compute_time if record_timings else 0.0
    logs.n_ca_constraints[k, i] = step.n_ca_rows
    logs.stale_neighbours[k, i] = len(step.stale_neighbours)
    logs.plan_age[k, i] = step.plan_age
    logs.leader_age[k, i] = step.leader_age


def _fill_references(setup: ClosedLoopSetup, logs: ClosedLoopLogs) -> None:
    """eta_ref and eta_des (reference + offsets) at the samples of the current block."""
    n_rows = logs.samples_done - logs.row0
    if n_rows <= 0:
        return
    ref = setup.reference_at(np.asarray(logs.time[logs.row0 : logs.samples_done]))
    logs.arrays["eta_ref"][:n_rows] = ref
    logs.arrays["eta_des"][:n_rows] = ref[:, None, :] + setup.offsets[None, :, :]


def _flush(setup: ClosedLoopSetup, logs: ClosedLoopLogs) -> None:
    """Append the current block to the sink and start the next one."""
    assert setup.sink is not None
    _fill_references(setup, logs)
    n_rows = logs.samples_done - logs.row0
    n_per = logs.periods_done - logs.period0
    block: dict[str, NDArray[Any]] = {}
    for name, arr in logs.arrays.items():
        if name in PERIOD_ARRAYS:
            block[name] = arr[:n_per]
        elif name == "tau_d_hat_all":
            block[name] = arr[:, :n_rows]
        else:
            block[name] = arr[:n_rows]
    setup.sink.append(
        logs.time[logs.row0 : logs.samples_done],
        logs.period[logs.period0 : logs.periods_done],
        block,
    )
    for name, arr in logs.arrays.items():
        arr.fill(logs.fill[name])
    logs.row0 = logs.samples_done
    logs.period0 = logs.periods_done


def _abort_not_finite(traj_eta: FloatArray, traj_nu: FloatArray, t0: float, dt: float) -> None:
    """Raise :class:`SimulationAborted` at the first plant step whose state is not finite."""
    bad = ~(np.isfinite(traj_eta).all(axis=2) & np.isfinite(traj_nu).all(axis=2))
    if bad.any():
        step, auv = (int(x[0]) for x in np.nonzero(bad))
        raise SimulationAborted(
            f"state of AUV {auv + 1} became NaN at t = {t0 + step * dt:.2f} s",
            StopReason.NOT_FINITE,
        )


def _check_state(eta: FloatArray, nu: FloatArray, t: float) -> None:
    """Raise :class:`SimulationAborted` when the state at ``t`` left the model's range."""
    # one sum is NaN or inf when any state is (the precise check only then)
    if not math.isfinite(float(eta.sum() + nu.sum())):
        bad = ~np.isfinite(eta).all(axis=1) | ~np.isfinite(nu).all(axis=1)
        if bad.any():
            raise SimulationAborted(
                f"state of AUV {int(np.flatnonzero(bad)[0]) + 1} became NaN at t = {t:.2f} s",
                StopReason.NOT_FINITE,
            )
    if float(np.abs(eta[:, 3]).max()) >= MAX_PITCH:
        i = int(np.flatnonzero(np.abs(eta[:, 3]) >= MAX_PITCH)[0])
        raise SimulationAborted(
            f"AUV {i + 1} pitched to {np.rad2deg(eta[i, 3]):.1f} deg at t = {t:.2f} s "
            "(|theta| >= 80 deg: J of eq. (3) is near-singular)",
            StopReason.PITCH_LIMIT,
        )


#: What ``promises`` returns without a broadcast commitment.
_NO_PROMISES: tuple[None, None] = (None, None)


def promises(
    setup: ClosedLoopSetup, k: int, i: int, near: Sequence[Message]
) -> tuple[list[Commitment | None] | None, BroadcastBox | None]:
    """``Agent.step``'s ``commitments`` and ``broadcast`` of vehicle i at period k: per
    proximity plan in ``near`` its sender's promise, and the vehicle's own last broadcast
    with its box (docs/safety.md "Broadcast commitment"). They exist only on a comm link
    with the robust rows; the fleet's world sends the same (docs/protocol.md)."""
    ex = setup.exchange
    if not setup.safety or not isinstance(ex, CommExchange):
        return _NO_PROMISES
    return [ex.commitment(i, m.sender, k) for m in near], ex.broadcast_reference(i, k)


class _Grid(NamedTuple):
    """The run's sizes: periods, plant substeps per period, logged samples, block sizes."""

    n_periods: int
    n_sub: int
    n_log: int
    block_periods: int
    block_rows: int

    @classmethod
    def of(cls, setup: ClosedLoopSetup) -> _Grid:
        n_sub = round(setup.controller_period / setup.plant_step)
        n_periods = int(np.floor(setup.duration / setup.controller_period + 1e-9))
        L = setup.log_every
        n_log = -(-(n_periods * n_sub) // L)
        if setup.sink is None:
            return cls(n_periods, n_sub, n_log, max(n_periods, 1), n_log)
        block_periods = max(1, min(int(setup.sink.block_periods), n_periods))
        return cls(
            n_periods, n_sub, n_log, block_periods, min(n_log, block_periods * n_sub // L + 2)
        )


class _Run:
    """The working state of one run and the closed loop's steps (module docstring, 0-5)."""

    def __init__(self, setup: ClosedLoopSetup) -> None:
        self.setup = setup
        self.grid = grid = _Grid.of(setup)
        self.logs = _allocate(
            setup, grid.n_periods, grid.n_log, grid.block_periods, grid.block_rows
        )
        n, n_sub = len(setup.agents), grid.n_sub
        self.n_obs = len(setup.observer_names)
        self.eta = np.array(setup.eta0, dtype=float)
        self.nu = np.array(setup.nu0, dtype=float)
        # Row 0: the state at the start of the period; row j + 1: after plant step j. Rows
        # 0..n_sub-1 are then the measurements at the start of each step (the observers' input).
        self.traj_eta = np.empty((n_sub + 1, n, 5))
        self.traj_nu = np.empty((n_sub + 1, n, 5))
        self.buf_tau_d = np.empty((n_sub, n, 5))
        self.buf_tau_c = np.empty((n_sub, n, 5))
        # est[o, j]: observer o's estimate valid at the start of step j (row 0 carried over
        # from the previous period: the output of its last update).
        self.est = np.zeros((self.n_obs, n_sub + 1, n, 5))
        self.bank = ObserverBank([agent.observers for agent in setup.agents])
        self.tau = np.zeros((n, 5))
        self.v_cmd = np.full((n, 5), np.nan)
        self.no_candidates = [np.empty(0, dtype=np.intp)] * n
        self.active = 0 if setup.agents and setup.agents[0].observer is not None else -1
        self.period_logs = _PeriodLogs(*(self.logs.arrays[name] for name in _PeriodLogs._fields))

    def start(self) -> None:
        """Reset the observers on the first measurement; every vehicle "broadcasts" its pose."""
        setup, eta, nu = self.setup, self.eta, self.nu
        sensors, nav = setup.sensors, setup.navigation
        if nav is not None:
            meas_eta, meas_nu = nav.start(eta, nu)
            eta = meas_eta  # what each vehicle believes it holds
        else:
            meas_eta, meas_nu = (eta, nu) if sensors is None else sensors.measure(0, eta, nu)
        self.reset_observers(meas_eta, meas_nu)
        H, Ts = setup.horizon, setup.controller_period
        setup.exchange.post(
            [
                Message(i, START_STAMP, launch_plan(eta[i], nu[i], Ts, H))
                for i in range(len(setup.agents))
            ]
        )

    def reset_observers(self, meas_eta: FloatArray, meas_nu: FloatArray) -> None:
        """Every vehicle's observers start from its first measurement (z1_hat = z1(0))."""
        for i, agent in enumerate(self.setup.agents):
            agent.reset_observers(meas_eta[i], meas_nu[i])

    def period(self, k: int) -> None:
        """One controller period k: steps 0-5, the logging, then the state check."""
        setup, logs = self.setup, self.logs
        kb = k - logs.period0  # period index inside the current block
        self.begin_period(k)
        messages = self.plan(k, kb)
        applied = self.advance(k)
        self.observe(k)
        l0 = time.perf_counter()
        self.log_samples(k, applied)
        self.est[:, 0] = self.est[:, -1]
        self.eta = self.traj_eta[-1].copy()
        self.nu = self.traj_nu[-1].copy()
        if setup.navigation is not None:
            setup.navigation.log_period(logs.arrays, kb)
        if isinstance(setup.exchange, CommExchange):  # 5, over the link from the true poses
            setup.exchange.observe(self.eta)
            setup.exchange.post(messages)
            setup.exchange.record(k, logs.arrays, kb)
        else:
            setup.exchange.post(messages)  # 5
        logs.periods_done = k + 1
        if setup.sink is not None and logs.periods_done - logs.period0 == self.grid.block_periods:
            _flush(setup, logs)
        logs.logging_time += time.perf_counter() - l0
        _check_state(self.eta, self.nu, (k + 1) * setup.controller_period)

    def begin_period(self, k: int) -> None:
        """0: the faults due at k take effect; the leader broadcasts eta_r(k+1..k+Np)."""
        setup = self.setup
        if setup.faults is not None:
            setup.faults.begin_period(k, setup.agents)
        H = setup.horizon
        setup.exchange.post_leader(
            Message(sender=LEADER, stamp=k, y_plan=setup.leader_grid[k + 1 : k + 1 + H])
        )

    def sense(self, k: int, kb: int) -> tuple[FloatArray, FloatArray, list[NDArray[np.intp]]]:
        """1: every vehicle's measurement, and who may hear whom for collision avoidance."""
        setup, exchange, sensors = self.setup, self.setup.exchange, self.setup.sensors
        if setup.navigation is not None:
            meas_eta, meas_nu = setup.navigation.measure()
            for agent, margin in zip(setup.agents, setup.navigation.position_bound(), strict=True):
                agent.set_position_margin(margin)
        elif sensors is not None:
            meas_eta, meas_nu = sensors.measure(k, self.eta, self.nu)
            self.logs.arrays["position_fix_age"][kb] = sensors.fix_age
        else:
            meas_eta, meas_nu = self.eta, self.nu
        candidates = (
            exchange.proximity_candidates(setup.ca_radius, k)
            if setup.ca_radius > 0
            else self.no_candidates
        )
        return meas_eta, meas_nu, candidates

    def plan(self, k: int, kb: int) -> list[Message]:
        """1-3: every vehicle measures its state and plans; returns the plans to broadcast."""
        setup, logs = self.setup, self.logs
        exchange = setup.exchange
        c0 = time.perf_counter()
        meas_eta, meas_nu, candidates = self.sense(k, kb)
        messages: list[Message] = []
        for i, agent in enumerate(setup.agents):
            leader = exchange.received(i, LEADER) if agent.config.hears_leader else None
            inbox = [exchange.received(i, j) for j in agent.config.neighbours]
            near = [
                m for j in candidates[i] if (m := exchange.proximity_plan(i, int(j))) is not None
            ]
            promised = promises(setup, k, i, near)
            step = agent.step(k, meas_eta[i], meas_nu[i], leader, inbox, near, *promised)
            self.record_step(kb, i, step)
            messages.append(step.message)
        logs.controller_time += time.perf_counter() - c0
        return messages

    def record_step(self, kb: int, i: int, step: AgentStep) -> None:
        """3: vehicle i's force and command of the period, and its step's logs (period kb of
        the block); the one place a step is logged (the fleet's world logs its agents' too)."""
        self.tau[i] = step.tau
        self.v_cmd[i] = step.v_cmd
        logs = self.logs
        _record_stats(self.period_logs, kb, i, step, self.setup.record_timings)
        if self.setup.safety:
            _record_safety(logs.arrays, kb, i, step)
        if self.setup.log_plans:
            logs.arrays["plan"][kb, i] = step.message.y_plan
        logs.stale_events += len(step.stale_neighbours)

    def advance(self, k: int) -> FloatArray:
        """4: the true actuators, then the true plant with the applied tau held (returned)."""
        setup = self.setup
        p0 = time.perf_counter()
        n_sub, dt = self.grid.n_sub, setup.plant_step
        t0 = k * setup.controller_period
        applied = self.tau if setup.faults is None else setup.faults.actuators.apply(k, self.tau)
        current = None
        if setup.current is not None:
            current = setup.current(t0 + dt * np.arange(n_sub + 1, dtype=np.float64))
        self.traj_eta[0] = self.eta
        self.traj_nu[0] = self.nu
        setup.plant.advance(
            self.eta, self.nu, applied, t0, n_sub, current, self.traj_eta[1:], self.traj_nu[1:],
            self.buf_tau_d, self.buf_tau_c,
        )  # fmt: skip
        self.logs.plant_time += time.perf_counter() - p0
        return applied

    def observe(self, k: int) -> None:
        """4: the observers, fed the plant-rate measurements and the commanded tau."""
        setup = self.setup
        o0 = time.perf_counter()
        nu_seq, eta_seq = self.traj_nu[:-1], self.traj_eta[:-1]
        obs_in = nu_seq if setup.sensors is None else setup.sensors.measure_fine(nu_seq)
        try:
            if setup.navigation is not None:  # the observers read the plant-rate estimate
                obs_in, eta_seq = setup.navigation.after_plant(
                    k, self.tau, self.traj_eta, self.traj_nu
                )
            if self.n_obs:
                self.bank.run(obs_in, eta_seq, self.tau, setup.plant_step, self.est[:, 1:])
        except ValueError:  # the plant's state left the finite range in this period
            t0 = k * setup.controller_period
            _abort_not_finite(self.traj_eta, self.traj_nu, t0, setup.plant_step)
            raise
        self.logs.observer_time += time.perf_counter() - o0

    def log_samples(self, k: int, applied: FloatArray) -> None:
        """Log the samples of period k (the state at the start of each logged plant step).

        Steps first, first + L, ... are the consecutive rows from (g0 + first) / L on.
        """
        logs, a, L, n_sub = self.logs, self.logs.arrays, self.setup.log_every, self.grid.n_sub
        g0 = k * n_sub
        first = (-g0) % L
        if first >= n_sub:
            return
        r0 = (g0 + first) // L - logs.row0
        r1 = r0 + len(range(first, n_sub, L))
        a["eta"][r0:r1] = self.traj_eta[:-1][first::L]
        a["nu"][r0:r1] = self.traj_nu[:-1][first::L]
        a["tau"][r0:r1] = applied
        a["tau_d"][r0:r1] = self.buf_tau_d[first::L]
        a["v_cmd"][r0:r1] = self.v_cmd
        if "tau_cmd" in a:
            a["tau_cmd"][r0:r1] = self.tau
        a["tau_d_hat_all"][:, r0:r1] = self.est[:, first:n_sub:L]
        if self.active >= 0:
            a["tau_d_hat"][r0:r1] = self.est[self.active, first:n_sub:L]
        if self.setup.navigation is not None:
            self.setup.navigation.log_samples(a, r0, r1, first, L)
        logs.samples_done = logs.row0 + r1

    def finish(self, wall_start: float) -> None:
        """Flush the last block (or fill the references) and the fault counters."""
        setup, logs = self.setup, self.logs
        if setup.sink is not None:
            if logs.periods_done > logs.period0 or logs.samples_done > logs.row0:
                _flush(setup, logs)
        else:
            _fill_references(setup, logs)
        logs.counters = {
            "messages_lost": setup.exchange.messages_lost,
            "messages_delivered": setup.exchange.messages_delivered,
            "qp_failures_injected": 0 if setup.faults is None else setup.faults.injected_failures,
        }
        if setup.record_timings:
            logs.wall_time = time.perf_counter() - wall_start
        else:
            logs.controller_time = logs.plant_time = logs.observer_time = logs.logging_time = 0.0


#: The steps of one run, for a loop whose vehicles plan elsewhere (auvdmpc.fleet.world
#: overrides ``plan`` and ``observe``: its agents are processes).
ClosedLoopRun = _Run


def run_closed_loop(setup: ClosedLoopSetup, run: _Run | None = None) -> ClosedLoopLogs:
    """Run the closed loop; never raises for a diverging state (the logs say why it stopped).

    A state that becomes NaN or leaves the model's range (|theta| >= 80 deg, where J of
    eq. (3) is near-singular) stops the run; the logs hold everything up to that point
    with ``complete = False``, the reason text and its :class:`StopReason`. Ctrl-C
    (KeyboardInterrupt) stops it the same way. With ``setup.sink`` every finished block,
    the last partial one included, has been appended to the sink when this returns.
    ``run`` is a :data:`ClosedLoopRun` of ``setup`` with steps of its own (default: the
    simulator's).
    """
    wall_start = time.perf_counter()
    run = _Run(setup) if run is None else run
    logs = run.logs
    run.start()
    n_periods = run.grid.n_periods
    try:
        with interrupt_flag() as ctrl_c:
            for k in range(n_periods):
                if ctrl_c.is_set():  # a callback swallowed the KeyboardInterrupt
                    raise KeyboardInterrupt
                if setup.should_stop is not None and setup.should_stop():
                    logs.reason, logs.stop = "interrupted", StopReason.STOP_REQUESTED
                    break
                run.period(k)
                if setup.progress is not None:
                    setup.progress(k + 1, n_periods)
            else:
                logs.complete = True
    except SimulationAborted as exc:
        logs.reason, logs.stop = str(exc), exc.stop
    except KeyboardInterrupt:
        logs.reason, logs.stop = "interrupted (Ctrl-C)", StopReason.CTRL_C
    run.finish(wall_start)
    return logs


def trim(logs: ClosedLoopLogs) -> tuple[FloatArray, FloatArray, dict[str, NDArray[Any]]]:
    """The logged part of an (possibly incomplete) run held in memory: time, period, arrays.

    Raises
    ------
    ValueError
        For the logs of a streamed run (its arrays hold only the last block).
    """
    if logs.row0 or logs.period0:
        raise ValueError("logs: a streamed run's logs are in its sink, not in memory")
    ns = logs.samples_done
    npd = logs.periods_done
    out: dict[str, NDArray[Any]] = {}
    for name, arr in logs.arrays.items():
        if name == "tau_d_hat_all":
            out[name] = arr[:, :ns]
        elif name in PERIOD_ARRAYS:
            out[name] = arr[:npd]
        else:
            out[name] = arr[:ns]
    return logs.time[:ns], logs.period[:npd], out


__all__: Sequence[str] = [
    "PERIOD_ARRAYS",
    "ClosedLoopLogs",
    "ClosedLoopRun",
    "ClosedLoopSetup",
    "LogSink",
    "SimulationAborted",
    "StopReason",
    "run_closed_loop",
    "trim",
]
