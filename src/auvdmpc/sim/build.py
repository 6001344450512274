"""Build a closed-loop run from a validated scenario (the only place config meets code).

Controllers, observers and the plant take small settings objects of their own; this module
maps the scenario's sections onto them, draws the seeded initial conditions and model
errors, and assembles :class:`auvdmpc.sim.closed_loop.ClosedLoopSetup`.

Seeds: one ``numpy.random.SeedSequence(seed)`` is split into independent streams for the
initial conditions, the model errors, the current, the sensor noise and the faults (message
losses), so changing one option never changes the draws of another.

Faults (the scenario's ``faults`` section, docs/faults.md) are mapped onto
:class:`auvdmpc.network.LinkFaults` (loss, delay, links down), :class:`auvdmpc.sim.faults.Sensors`
(noise, position dropout) and :class:`auvdmpc.sim.faults.FaultSchedule` (degraded and
stopped actuators, forced QP failures). A fault at time t acts from the first controller
period starting at or after t.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from auvdmpc.agent import Agent, AgentConfig
from auvdmpc.comm.exchange import CommExchange
from auvdmpc.config.scenario import LaguerreConfig, Scenario
from auvdmpc.environment import SensorNoise, make_current
from auvdmpc.formation import relative_offsets
from auvdmpc.mpc import (
    CollisionSettings,
    InnerLoop,
    InnerLoopSettings,
    LaguerreSettings,
    OuterLoop,
    OuterLoopSettings,
    QPSolver,
    SingleLoop,
    SingleLoopSettings,
    TerminalSettings,
    make_solver,
)
from auvdmpc.network import NEVER, LinkFaults, MissionTrack, PlanExchange, mission_track
from auvdmpc.observers import DisturbanceObserver, make_observer
from auvdmpc.scheme import Scheme
from auvdmpc.sim.closed_loop import ClosedLoopSetup, LogSink
from auvdmpc.sim.faults import (
    Actuators,
    Degradation,
    FailingSolver,
    FaultSchedule,
    Sensors,
    first_period_at,
)
from auvdmpc.sim.navigation import navigation_loop
from auvdmpc.sim.plant import Plant
from auvdmpc.vehicle import VehicleParameters

FloatArray = NDArray[np.float64]

#: Streams split from the scenario seed (order fixed: appending keeps old draws).
_STREAMS = ("initial", "uncertainty", "current", "noise", "faults", "navigation")


@dataclass(frozen=True)
class Seeds:
    """Independent child seeds of the scenario seed, one per random stream."""

    initial: np.random.SeedSequence
    uncertainty: np.random.SeedSequence
    current: np.random.SeedSequence
    noise: np.random.SeedSequence
    faults: np.random.SeedSequence
    navigation: np.random.SeedSequence

    @classmethod
    def from_seed(cls, seed: int) -> Seeds:
        children = np.random.SeedSequence(seed).spawn(len(_STREAMS))
        return cls(*children)


def draw_initial_poses(scenario: Scenario, rng: np.random.Generator) -> FloatArray:
    """Initial eta per AUV (Section 4 ranges), redrawing any AUV too close to an earlier one.

    docs/decisions.md "Simulation": a vehicle drawn closer than ``min_separation`` (r_s + 1 m)
    to an earlier one is drawn again.
    """
    ini = scenario.initial
    n = scenario.formation.n_auv
    if ini.kind == "explicit":
        assert ini.eta is not None
        return np.array(ini.eta, dtype=float)
    lo = np.array([ini.x[0], ini.y[0], ini.z[0], ini.theta[0], ini.psi[0]])
    hi = np.array([ini.x[1], ini.y[1], ini.z[1], ini.theta[1], ini.psi[1]])
    eta = np.zeros((n, 5))
    max_tries = 10_000
    for i in range(n):
        for _ in range(max_tries):
            cand = rng.uniform(lo, hi)
            if (
                i == 0
                or np.min(np.linalg.norm(eta[:i, :3] - cand[:3], axis=1)) >= ini.min_separation
            ):
                eta[i] = cand
                break
        else:
            raise ValueError(
                f"initial: could not place AUV {i + 1} at least {ini.min_separation:g} m from the "
                f"others within the ranges after {max_tries} draws; widen the ranges or lower "
                "initial.min_separation"
            )
    return eta


def _laguerre(cfg: LaguerreConfig | None, scheme: Scheme) -> LaguerreSettings | None:
    """Laguerre parameterisation only in scheme (a) (docs/decisions.md "Simulation")."""
    if cfg is None or not scheme.laguerre:
        return None
    return LaguerreSettings(a=tuple(cfg.a), M=tuple(cfg.M))  # type: ignore[arg-type]


def constraint_sample_indices(count: int | None, Np: int) -> tuple[int, ...] | None:
    """The scenario's ``constraint_samples`` (a count) as the settings' sample indices.

    ``count`` indices spread evenly over 0..Np-1; None (every sample) for None or
    ``count >= Np`` (docs/decisions.md "Orchestration and typed seams").
    """
    if count is None or count >= Np:
        return None
    return tuple(sorted({round(float(v)) for v in np.linspace(0, Np - 1, count)}))


def controller_settings(
    scenario: Scenario, scheme: str
) -> tuple[OuterLoopSettings | SingleLoopSettings, InnerLoopSettings | None]:
    """The controller settings of one vehicle under ``scheme``."""
    scheme = Scheme.parse(scheme)
    o = scenario.outer
    i = scenario.inner
    Ts = scenario.controller_period
    col = o.collision
    collision = CollisionSettings(
        enabled=col.enabled,
        r_s=col.r_s,
        r_d=col.r_d,
        form=col.form,
        margin=col.margin,
        penalty=col.penalty,
        tube=col.tube,
        anchor=col.anchor,
        heading_anchor=col.heading_anchor,
        commitment=col.commitment,
        pitch_max=col.pitch_max,
        guarantee_leads=col.guarantee_leads,
        backup_tolerance=col.backup_tolerance,
        velocity_tube=col.velocity_tube,
        velocity_tube_growth=col.velocity_tube_growth,
        velocity_tube_max=col.velocity_tube_max,
        rate_tube=col.rate_tube,
    )
    if not scheme.dual_loop:
        single = SingleLoopSettings(
            Ts=Ts,
            Np=o.Np,
            Nc=o.Nc,
            Q_f=o.Q_f,
            Q_n=o.Q_n,
            R=i.R,
            du_min=i.du_min,
            du_max=i.du_max,
            tau_min=i.tau_min,
            tau_max=i.tau_max,
            u_min=o.u_min,
            u_max=o.u_max,
            laguerre=None,
            constraint_sample_indices=constraint_sample_indices(o.constraint_samples, o.Np),
            jacobian=o.jacobian,
            collision=collision,
            dv_min=o.du_min,
            dv_max=o.du_max,
        )
        return single, None
    outer = OuterLoopSettings(
        Ts=Ts,
        Np=o.Np,
        Nc=o.Nc,
        Q_f=o.Q_f,
        Q_n=o.Q_n,
        R=o.R,
        du_min=o.du_min,
        du_max=o.du_max,
        u_min=o.u_min,
        u_max=o.u_max,
        laguerre=_laguerre(o.laguerre, scheme),
        constraint_sample_indices=constraint_sample_indices(o.constraint_samples, o.Np),
        jacobian=o.jacobian,
        collision=collision,
    )
    inner = InnerLoopSettings(
        Ts=Ts,
        Np=i.Np,
        Nc=i.Nc,
        Q=i.Q,
        R=i.R,
        du_min=i.du_min,
        du_max=i.du_max,
        tau_min=i.tau_min,
        tau_max=i.tau_max,
        laguerre=_laguerre(i.laguerre, scheme),
        constraint_sample_indices=constraint_sample_indices(i.constraint_samples, i.Np),
        terminal=TerminalSettings(enabled=i.terminal.enabled, penalty=i.terminal.penalty),
    )
    return outer, inner


def plant_parameters(
    scenario: Scenario, nominal: VehicleParameters, seeds: Seeds
) -> list[VehicleParameters]:
    """True plant parameters per AUV (Section 4: 80 % of the nominal M, C, D)."""
    n = scenario.formation.n_auv
    unc = scenario.uncertainty
    if unc.kind == "none":
        return [nominal] * n
    if unc.kind == "scale":
        s = unc.scale
        return [nominal.scaled(s, s, s)] * n
    rng = np.random.default_rng(seeds.uncertainty)
    return [nominal.perturbed(rng, unc.random_relative) for _ in range(n)]


def observer_names(scenario: Scenario, scheme: str) -> list[str]:
    """Observers run per AUV: the active one (not in scheme c), then the compared ones."""
    uses_observer = Scheme.parse(scheme).uses_observer
    obs = scenario.observer
    names: list[str] = [obs.kind] if uses_observer else []
    if scenario.output.compare_observers:
        names += [k for k in obs.compare if k not in names]
        if not uses_observer and obs.kind not in names:
            names.insert(0, obs.kind)
    return names


def _make_observer(
    scenario: Scenario, kind: str, nominal: VehicleParameters
) -> DisturbanceObserver:
    o = scenario.observer
    return make_observer(
        kind, nominal, alpha1=o.alpha1, beta1=o.beta1, beta2=o.beta2, beta3=o.beta3
    )


def link_faults(scenario: Scenario, seeds: Seeds) -> LinkFaults | None:
    """The network faults of ``scenario`` (None when it has none)."""
    comm = scenario.faults.comm
    if comm.loss_probability == 0 and comm.delay_periods == 0 and not comm.link_down:
        return None
    n = scenario.n_auv
    down_from = np.full((n, n + 1), NEVER, dtype=np.int64)
    for link in comm.link_down:
        col = n if link.from_ == 0 else link.from_ - 1
        row = link.to - 1
        down_from[row, col] = min(
            int(down_from[row, col]), first_period_at(link.at, scenario.controller_period)
        )
    return LinkFaults(
        loss_probability=comm.loss_probability,
        burst_length=comm.burst_length,
        delay_periods=comm.delay_periods,
        down_from=down_from,
        seed=int(seeds.faults.generate_state(1)[0]),
    )


def sensors(scenario: Scenario, seeds: Seeds) -> Sensors | None:
    """The sensor model: ``disturbance.sensor_noise`` and ``faults.sensing`` combined.

    The noise of both sections adds in quadrature (independent errors); it is drawn from
    the ``noise`` stream, the controller-rate pose and velocity from one generator and the
    plant-rate velocities the observers see from a second one. None for perfect sensors.
    """
    noise_cfg = scenario.disturbance.sensor_noise
    sensing = scenario.faults.sensing
    position_sigma = math.hypot(noise_cfg.position_sigma, sensing.position_sigma)
    velocity_sigma = math.hypot(noise_cfg.velocity_sigma, sensing.velocity_sigma)
    noise_seed = int(seeds.noise.generate_state(1)[0])
    noise = SensorNoise(position_sigma, noise_cfg.attitude_sigma, velocity_sigma, noise_seed)
    fine = SensorNoise(0.0, 0.0, velocity_sigma, noise_seed + 1)
    dropout = None
    mask = None
    if sensing.dropout is not None:
        Ts = scenario.controller_period
        first = first_period_at(sensing.dropout.start, Ts)
        end = max(first + 1, first_period_at(sensing.dropout.end, Ts))
        dropout = (first, end)
        if sensing.dropout.auv is not None:
            mask = np.arange(scenario.n_auv) == sensing.dropout.auv - 1
    dead_reckoning = sensing.dropout is not None and sensing.dropout.mode == "dead_reckoning"
    model = Sensors(
        scenario.n_auv,
        noise,
        fine,
        dropout,
        mask,
        dead_reckoning=dead_reckoning,
        controller_period=scenario.controller_period,
    )
    return model if model.enabled else None


def actuators(scenario: Scenario) -> Actuators | None:
    """The degraded and stopped actuators of ``scenario`` (None when it has none)."""
    act = scenario.faults.actuation
    if not act.degrade and not act.stop:
        return None
    Ts = scenario.controller_period
    return Actuators(
        scenario.inner.tau_min,
        scenario.inner.tau_max,
        scenario.n_auv,
        [
            Degradation(
                auv=d.auv - 1,
                dof=d.dof,
                fraction=d.fraction,
                period=first_period_at(d.at, Ts),
                controller_told=d.controller_told,
            )
            for d in act.degrade
        ],
        [(stop.auv - 1, first_period_at(stop.at, Ts)) for stop in act.stop],
    )


def _with_collision(scenario: Scenario, collision: bool | None) -> Scenario:
    """``scenario`` with ``outer.collision.enabled`` overridden (unchanged for None)."""
    if collision is None:
        return scenario
    col = scenario.outer.collision.model_copy(update={"enabled": collision})
    outer = scenario.outer.model_copy(update={"collision": col})
    return scenario.model_copy(update={"outer": outer})


class _Solvers:
    """Makes every QP solver of a run; those of ``faults.numerical`` fail when told to."""

    def __init__(self, scenario: Scenario) -> None:
        self.config = scenario.solver
        self.failing_at: dict[int, set[int]] = {}
        for failure in scenario.faults.numerical.fail_qp_at:
            self.failing_at.setdefault(failure.auv - 1, set()).add(failure.period)
        self.failing: list[FailingSolver] = []
        """The wrapped solvers made so far (the fault schedule counts their failures)."""
        self.force: list[QPSolver] = []
        """Per AUV, the solver of the loop that plans tau (kept when that loop is rebuilt)."""

    def new(self, i: int) -> QPSolver:
        """A solver for AUV ``i`` (wrapped when one of its QPs is forced to fail)."""
        cfg = self.config
        base = make_solver(cfg.backend, cfg.max_iterations, cfg.tolerance)
        if i not in self.failing_at:
            return base
        wrapped = FailingSolver(base, frozenset(self.failing_at[i]))
        self.failing.append(wrapped)
        return wrapped


class _Controllers(NamedTuple):
    """What every agent of a run is built from (one vehicle's settings serve all)."""

    scheme: Scheme
    outer: OuterLoopSettings | SingleLoopSettings
    """Outer-loop settings, or the single loop's (scheme c)."""
    inner: InnerLoopSettings | None
    nominal: VehicleParameters
    observer_names: list[str]


def _agents(
    scenario: Scenario, ctl: _Controllers, solvers: _Solvers, mission: MissionTrack
) -> list[Agent]:
    """One agent per AUV: its place in the formation and the graph, its observers, its
    dual loop (or single loop, scheme c) and the mission it holds before the dive."""
    offsets = scenario.formation.slots()
    rel = relative_offsets(offsets)
    graph = scenario.topology.graph()
    agents: list[Agent] = []
    for i in range(scenario.formation.n_auv):
        nb = tuple(graph.neighbours(i))
        cfg = AgentConfig(
            index=i,
            offset=offsets[i].copy(),
            neighbours=nb,
            neighbour_weights=tuple(graph.weight(i, j) for j in nb),
            neighbour_offsets=np.array([rel[i, j] for j in nb]).reshape(len(nb), 5),
            hears_leader=bool(graph.hears_leader[i]),
            scheme=ctl.scheme,
            stale_extrapolation=scenario.faults.comm.stale_extrapolation,
            mission=mission,
        )
        observers = [_make_observer(scenario, k, ctl.nominal) for k in ctl.observer_names]
        if not ctl.scheme.dual_loop:
            assert isinstance(ctl.outer, SingleLoopSettings)
            solvers.force.append(solvers.new(i))
            single = SingleLoop(ctl.outer, ctl.nominal, solvers.force[i])
            agents.append(Agent(cfg, observer=None, single=single, shadow_observers=observers))
            continue
        assert isinstance(ctl.outer, OuterLoopSettings) and ctl.inner is not None
        outer = OuterLoop(ctl.outer, solvers.new(i))
        solvers.force.append(solvers.new(i))
        inner = InnerLoop(ctl.inner, ctl.nominal, solvers.force[i])
        agents.append(
            Agent(
                cfg, observer=observers[0], outer=outer, inner=inner, shadow_observers=observers[1:]
            )
        )
    return agents


def _five(v: FloatArray) -> tuple[float, float, float, float, float]:
    """A per-DOF bound (5,) as the settings' tuple."""
    return (float(v[0]), float(v[1]), float(v[2]), float(v[3]), float(v[4]))


def _fault_schedule(
    scenario: Scenario, ctl: _Controllers, solvers: _Solvers
) -> FaultSchedule | None:
    """Degraded and stopped actuators and forced QP failures (None when there are none)."""

    def rebuild(i: int, tau_min: FloatArray, tau_max: FloatArray) -> InnerLoop | SingleLoop:
        """AUV i's force-planning loop with the bounds (39) of a degraded actuator."""
        lo, hi = _five(tau_min), _five(tau_max)
        if isinstance(ctl.outer, SingleLoopSettings):
            settings = replace(ctl.outer, tau_min=lo, tau_max=hi)
            return SingleLoop(settings, ctl.nominal, solvers.force[i])
        assert ctl.inner is not None
        inner = replace(ctl.inner, tau_min=lo, tau_max=hi)
        return InnerLoop(inner, ctl.nominal, solvers.force[i])

    true_actuators = actuators(scenario)
    if true_actuators is None and not solvers.failing:
        return None
    inner = scenario.inner
    return FaultSchedule(
        true_actuators or Actuators(inner.tau_min, inner.tau_max, scenario.n_auv),
        solvers.failing,
        rebuild,
    )


def _plant_and_current(
    scenario: Scenario, nominal: VehicleParameters, seeds: Seeds
) -> tuple[Plant, Callable[[FloatArray], FloatArray] | None]:
    """The true plant of every AUV and the current's sampler (None without a current)."""
    dist = scenario.disturbance
    dt = scenario.plant_step
    true_params = plant_parameters(scenario, nominal, seeds)
    plant = Plant(
        true_params, nominal, disturbance_gain=dist.paper_gain if dist.paper else 0.0, dt=dt
    )
    cur = dist.current
    current_model = make_current(
        cur.kind,
        cur.velocity,
        cur.sigma,
        cur.time_constant,
        int(seeds.current.generate_state(1)[0]),
        step=dt,
    )
    return plant, None if current_model is None else current_model.sample


def _initial_state(scenario: Scenario, seeds: Seeds) -> tuple[FloatArray, FloatArray]:
    """eta0 (drawn or given) and nu0 (given, or at rest)."""
    eta0 = draw_initial_poses(scenario, np.random.default_rng(seeds.initial))
    nu = scenario.initial.nu
    nu0 = np.zeros((scenario.formation.n_auv, 5)) if nu is None else np.array(nu, dtype=float)
    return eta0, nu0


def _exchange(
    scenario: Scenario,
    seeds: Seeds,
    horizon: int,
    widening: Callable[[int, float], float] | None,
    mission: MissionTrack,
) -> PlanExchange:
    """Today's exchange, or the link of the ``comm`` section (docs/communication.md);
    ``widening``: the proximity search's (docs/safety.md "Who enters the QP"); ``mission``:
    the receivers' continuation of stale plans when they continue them along it."""
    adjacency = scenario.topology.graph().adjacency
    if scenario.comm.is_default:
        faults = link_faults(scenario, seeds)
        # the robust rows read the launch poses whatever the link did (docs/safety.md)
        return PlanExchange(scenario.n_auv, adjacency, faults, widening, widening is not None)
    how = scenario.faults.comm.stale_extrapolation
    settings = scenario.comm.settings(scenario.seed, how)
    return CommExchange(
        scenario.n_auv, adjacency, settings, scenario.controller_period, horizon, widening,
        mission if how == "mission" else None,
    )  # fmt: skip


def build_setup(
    scenario: Scenario,
    *,
    scheme: str | None = None,
    collision: bool | None = None,
    progress: Callable[[int, int], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    sink: LogSink | None = None,
) -> ClosedLoopSetup:
    """Assemble a closed-loop run of ``scenario``.

    Parameters
    ----------
    scenario
        A validated scenario.
    scheme
        Override ``scenario.scheme`` (``a``, ``b`` or ``c``).
    collision
        Override ``outer.collision.enabled``.
    progress, should_stop
        Callbacks of the closed loop (progress bar, interruption).
    sink
        Stream the logs there block by block (:class:`auvdmpc.results.ResultStream`).
    """
    chosen = Scheme.parse(scenario.scheme if scheme is None else scheme)
    scenario = _with_collision(scenario, collision)
    seeds = Seeds.from_seed(scenario.seed)
    nominal = scenario.vehicle.parameters()
    outer_s, inner_s = controller_settings(scenario, chosen)
    names = observer_names(scenario, chosen)
    ctl = _Controllers(chosen, outer_s, inner_s, nominal, names)
    solvers = _Solvers(scenario)
    horizon = outer_s.Np
    Ts = scenario.controller_period
    reference = scenario.reference.reference()
    leader_grid = reference.evaluate(np.arange(scenario.n_periods + horizon + 1) * Ts)[0]
    o = scenario.outer
    mission = mission_track(leader_grid, np.array(o.du_min), np.array(o.du_max), Ts)
    agents = _agents(scenario, ctl, solvers, mission)
    schedule = _fault_schedule(scenario, ctl, solvers)

    def reference_at(t: FloatArray) -> FloatArray:
        return reference.evaluate(t)[0]

    plant, current = _plant_and_current(scenario, nominal, seeds)
    eta0, nu0 = _initial_state(scenario, seeds)
    col = scenario.outer.collision
    n_sub = scenario.steps_per_period
    navigation = navigation_loop(
        scenario.navigation, nominal, scenario.n_auv, scenario.plant_step, n_sub,
        scenario.n_periods * n_sub, np.random.default_rng(seeds.navigation),
    )  # fmt: skip
    # the robust rows' radius beyond r_s widens the search (docs/safety.md "Who enters the QP")
    first = agents[0]
    loop0 = first.outer if first.outer is not None else first.single
    layer = None if loop0 is None else loop0.safety
    widening = None if layer is None else layer.widening
    return ClosedLoopSetup(
        agents=agents,
        plant=plant,
        exchange=_exchange(scenario, seeds, horizon, widening, mission),
        leader_grid=leader_grid,
        reference_at=reference_at,
        offsets=scenario.formation.slots(),
        eta0=eta0,
        nu0=nu0,
        duration=scenario.duration,
        controller_period=Ts,
        plant_step=scenario.plant_step,
        log_every=scenario.output.log_every,
        horizon=horizon,
        # candidates for collision avoidance: plans whose bounding spheres come within r_d
        ca_radius=col.r_d if col.enabled else 0.0,
        safety=layer is not None,
        observer_names=names,
        sensors=sensors(scenario, seeds),
        faults=schedule,
        current=current,
        record_timings=scenario.output.timings,
        log_plans=scenario.output.plans,
        sink=sink,
        progress=progress,
        should_stop=should_stop,
        navigation=navigation,
    )
