"""Build a closed-loop run from a validated scenario (the only place config meets code).

Controllers, observers and the plant take small settings objects of their own; this module
maps the scenario's sections onto them, draws the seeded initial conditions and model
errors, and assembles :class:`auvdmpc.sim.closed_loop.ClosedLoopSetup`.

Seeds: one ``numpy.random.SeedSequence(seed)`` is split into independent streams for the
initial conditions, the model errors, the current and the sensor noise, so changing one
option never changes the draws of another.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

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
    SingleLoop,
    SingleLoopSettings,
    TerminalSettings,
    make_solver,
)
from auvdmpc.network import PlanExchange
from auvdmpc.observers import DisturbanceObserver, make_observer
from auvdmpc.sim.closed_loop import ClosedLoopSetup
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


def build_setup(
    scenario: Scenario,
    *,
    scheme: str | None = None,
    collision: bool | None = None,
    progress: Callable[[int, int], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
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
        )
        observers = [_make_observer(scenario, k, nominal) for k in names]
        active = None if scheme == "c" else observers[0]
        shadows = observers if scheme == "c" else observers[1:]
        solver_cfg = scenario.solver
        if scheme == "c":
            assert isinstance(outer_s, SingleLoopSettings)
            single = SingleLoop(
                outer_s,
                nominal,
                make_solver(solver_cfg.backend, solver_cfg.max_iterations, solver_cfg.tolerance),
            )
            agents.append(Agent(cfg, observer=None, single=single, shadow_observers=shadows))
        else:
            assert isinstance(outer_s, OuterLoopSettings) and inner_s is not None
            outer = OuterLoop(
                outer_s,
                make_solver(solver_cfg.backend, solver_cfg.max_iterations, solver_cfg.tolerance),
            )
            inner = InnerLoop(
                inner_s,
                nominal,
                make_solver(solver_cfg.backend, solver_cfg.max_iterations, solver_cfg.tolerance),
            )
            agents.append(
                Agent(cfg, observer=active, outer=outer, inner=inner, shadow_observers=shadows)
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

    noise_cfg = dist.sensor_noise
    noise_seed = int(seeds.noise.generate_state(1)[0])
    noise = SensorNoise(
        noise_cfg.position_sigma, noise_cfg.attitude_sigma, noise_cfg.velocity_sigma, noise_seed
    )
    measure = None
    measure_fine = None
    if noise.enabled:

        def measure(k: int, eta: FloatArray, nu: FloatArray) -> tuple[FloatArray, FloatArray]:
            return noise.apply(eta, nu)

        fine = SensorNoise(0.0, 0.0, noise_cfg.velocity_sigma, noise_seed + 1)
        if fine.enabled:

            def measure_fine(nu_seq: FloatArray) -> FloatArray:
                return fine.apply(np.zeros_like(nu_seq).reshape(-1, 5), nu_seq.reshape(-1, 5))[
                    1
                ].reshape(nu_seq.shape)

    eta0 = draw_initial_poses(scenario, np.random.default_rng(seeds.initial))
    nu0 = (
        np.zeros((n, 5))
        if scenario.initial.nu is None
        else np.array(scenario.initial.nu, dtype=float)
    )
    # Candidates for collision avoidance: plans whose bounding spheres come within r_d.
    ca_radius = scenario.outer.collision.r_d
    return ClosedLoopSetup(
        agents=agents,
        plant=plant,
        exchange=PlanExchange(n, graph.adjacency),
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
        observer_names=names,
        measure=measure,
        measure_fine=measure_fine,
        current=current,
        progress=progress,
        should_stop=should_stop,
    )
