"""Build a closed-loop run from a validated scenario (the only place config meets code).

Controllers, observers and the plant take small settings objects of their own; this module
maps the scenario's sections onto them, draws the seeded initial conditions and model
errors, and assembles :class:`auvdmpc.sim.closed_loop.ClosedLoopSetup`.

Seeds: one ``numpy.random.SeedSequence(seed)`` is split into independent streams for the
initial conditions, the model errors, the current, the sensor noise and the faults (message
losses), so changing one option never changes the draws of another.

Faults (the scenario's ``faults`` section, issue "Faults and bad input") are mapped onto
:class:`auvdmpc.network.LinkFaults` (loss, delay, links down), :class:`auvdmpc.sim.faults.Sensors`
(noise, position dropout) and :class:`auvdmpc.sim.faults.FaultSchedule` (degraded and
stopped actuators, forced QP failures). A fault at time t acts from the first controller
period starting at or after t.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from auvdmpc.agent import Agent, AgentConfig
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
from auvdmpc.network import NEVER, LinkFaults, PlanExchange
from auvdmpc.observers import DisturbanceObserver, make_observer
from auvdmpc.sim.closed_loop import ClosedLoopSetup, LogSink
from auvdmpc.sim.faults import (
    Actuators,
    Degradation,
    FailingSolver,
    FaultSchedule,
    Sensors,
    first_period_at,
)
from auvdmpc.sim.plant import Plant
from auvdmpc.vehicle import VehicleParameters

FloatArray = NDArray[np.float64]

#: Streams split from the scenario seed (order fixed: appending keeps old draws).
_STREAMS = ("initial", "uncertainty", "current", "noise", "faults")


@dataclass(frozen=True)
class Seeds:
    """Independent child seeds of the scenario seed, one per random stream."""

    initial: np.random.SeedSequence
    uncertainty: np.random.SeedSequence
    current: np.random.SeedSequence
    noise: np.random.SeedSequence
    faults: np.random.SeedSequence

    @classmethod
    def from_seed(cls, seed: int) -> Seeds:
        children = np.random.SeedSequence(seed).spawn(len(_STREAMS))
        return cls(*children)


def draw_initial_poses(scenario: Scenario, rng: np.random.Generator) -> FloatArray:
    """Initial eta per AUV (Section 4 ranges), redrawing any AUV too close to an earlier one.

    PAPER_NOTES "Simulation": a vehicle drawn closer than ``min_separation`` (r_s + 1 m)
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


def _laguerre(cfg: LaguerreConfig | None, scheme: str) -> LaguerreSettings | None:
    """Laguerre parameterisation only in scheme (a) (PAPER_NOTES "Simulation")."""
    if cfg is None or scheme != "a":
        return None
    return LaguerreSettings(a=tuple(cfg.a), M=tuple(cfg.M))  # type: ignore[arg-type]


def _samples(n: int | None, Np: int) -> tuple[int, ...] | None:
    """``constraint_samples: n`` -> n sample indices spread evenly over the horizon."""
    if n is None or n >= Np:
        return None
    return tuple(sorted({round(float(v)) for v in np.linspace(0, Np - 1, n)}))


def controller_settings(
    scenario: Scenario, scheme: str
) -> tuple[OuterLoopSettings | SingleLoopSettings, InnerLoopSettings | None]:
    """The controller settings of one vehicle under ``scheme``."""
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
    )
    if scheme == "c":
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
            constraint_samples=_samples(o.constraint_samples, o.Np),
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
        constraint_samples=_samples(o.constraint_samples, o.Np),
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
        constraint_samples=_samples(i.constraint_samples, i.Np),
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
    obs = scenario.observer
    names: list[str] = [] if scheme == "c" else [obs.kind]
    if scenario.output.compare_observers:
        names += [k for k in obs.compare if k not in names]
        if scheme == "c" and obs.kind not in names:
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
    scheme = scenario.scheme if scheme is None else scheme
    if scheme not in ("a", "b", "c"):
        raise ValueError(f"scheme: expected 'a', 'b' or 'c', got {scheme!r}")
    if collision is not None:
        scenario = scenario.model_copy(
            update={
                "outer": scenario.outer.model_copy(
                    update={
                        "collision": scenario.outer.collision.model_copy(
                            update={"enabled": collision}
                        )
                    }
                )
            }
        )
    seeds = Seeds.from_seed(scenario.seed)
    n = scenario.formation.n_auv
    nominal = scenario.vehicle.parameters()
    offsets = scenario.formation.slots()
    rel = relative_offsets(offsets)
    graph = scenario.topology.graph()
    reference = scenario.reference.reference()
    outer_s, inner_s = controller_settings(scenario, scheme)
    horizon = outer_s.Np
    names = observer_names(scenario, scheme)
    solver_cfg = scenario.solver
    failing_at: dict[int, set[int]] = {}
    for failure in scenario.faults.numerical.fail_qp_at:
        failing_at.setdefault(failure.auv - 1, set()).add(failure.period)
    failing: list[FailingSolver] = []

    def new_solver(i: int) -> QPSolver:
        base = make_solver(solver_cfg.backend, solver_cfg.max_iterations, solver_cfg.tolerance)
        if i not in failing_at:
            return base
        wrapped = FailingSolver(base, frozenset(failing_at[i]))
        failing.append(wrapped)
        return wrapped

    force_solvers: list[QPSolver] = []
    """Per AUV, the solver of the loop that plans tau (kept when that loop is rebuilt)."""
    agents: list[Agent] = []
    for i in range(n):
        nb = tuple(graph.neighbours(i))
        cfg = AgentConfig(
            index=i,
            offset=offsets[i].copy(),
            neighbours=nb,
            neighbour_weights=tuple(graph.weight(i, j) for j in nb),
            neighbour_offsets=np.array([rel[i, j] for j in nb]).reshape(len(nb), 5),
            hears_leader=bool(graph.hears_leader[i]),
            scheme=scheme,
            stale_extrapolation=scenario.faults.comm.stale_extrapolation,
        )
        observers = [_make_observer(scenario, k, nominal) for k in names]
        active = None if scheme == "c" else observers[0]
        shadows = observers if scheme == "c" else observers[1:]
        if scheme == "c":
            assert isinstance(outer_s, SingleLoopSettings)
            force_solvers.append(new_solver(i))
            single = SingleLoop(outer_s, nominal, force_solvers[i])
            agents.append(Agent(cfg, observer=None, single=single, shadow_observers=shadows))
        else:
            assert isinstance(outer_s, OuterLoopSettings) and inner_s is not None
            outer = OuterLoop(outer_s, new_solver(i))
            force_solvers.append(new_solver(i))
            inner = InnerLoop(inner_s, nominal, force_solvers[i])
            agents.append(
                Agent(cfg, observer=active, outer=outer, inner=inner, shadow_observers=shadows)
            )

    def rebuild(i: int, tau_min: FloatArray, tau_max: FloatArray) -> InnerLoop | SingleLoop:
        """AUV i's force-planning loop with the bounds (39) of a degraded actuator."""
        lo = (
            float(tau_min[0]),
            float(tau_min[1]),
            float(tau_min[2]),
            float(tau_min[3]),
            float(tau_min[4]),
        )
        hi = (
            float(tau_max[0]),
            float(tau_max[1]),
            float(tau_max[2]),
            float(tau_max[3]),
            float(tau_max[4]),
        )
        if isinstance(outer_s, SingleLoopSettings):
            return SingleLoop(replace(outer_s, tau_min=lo, tau_max=hi), nominal, force_solvers[i])
        assert inner_s is not None
        return InnerLoop(replace(inner_s, tau_min=lo, tau_max=hi), nominal, force_solvers[i])

    true_actuators = actuators(scenario)
    schedule = None
    if true_actuators is not None or failing:
        schedule = FaultSchedule(
            true_actuators or Actuators(scenario.inner.tau_min, scenario.inner.tau_max, n),
            failing,
            rebuild,
        )

    Ts = scenario.controller_period
    dt = scenario.plant_step
    n_periods = scenario.n_periods
    grid_t = np.arange(n_periods + horizon + 1) * Ts
    leader_grid = reference.evaluate(grid_t)[0]

    def reference_at(t: FloatArray) -> FloatArray:
        return reference.evaluate(t)[0]

    dist = scenario.disturbance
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
    current = None if current_model is None else current_model.sample

    eta0 = draw_initial_poses(scenario, np.random.default_rng(seeds.initial))
    nu0 = (
        np.zeros((n, 5))
        if scenario.initial.nu is None
        else np.array(scenario.initial.nu, dtype=float)
    )
    # Candidates for collision avoidance: plans whose bounding spheres come within r_d
    # (widened by the robust rows' radius beyond r_s, docs/safety.md "Who enters the QP").
    ca_radius = scenario.outer.collision.r_d
    loop0 = agents[0].single if scheme == "c" else agents[0].outer
    layer = None if loop0 is None else loop0.safety
    widening = None if layer is None else layer.widening
    return ClosedLoopSetup(
        agents=agents,
        plant=plant,
        exchange=PlanExchange(n, graph.adjacency, link_faults(scenario, seeds), widening),
        leader_grid=leader_grid,
        reference_at=reference_at,
        offsets=offsets,
        eta0=eta0,
        nu0=nu0,
        duration=scenario.duration,
        controller_period=Ts,
        plant_step=dt,
        log_every=scenario.output.log_every,
        horizon=horizon,
        ca_radius=ca_radius if scenario.outer.collision.enabled else 0.0,
        safety=layer is not None,
        observer_names=names,
        sensors=sensors(scenario, seeds),
        faults=schedule,
        current=current,
        record_timings=scenario.output.timings,
        sink=sink,
        progress=progress,
        should_stop=should_stop,
    )
