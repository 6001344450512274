"""The closed-loop formation system of Figure 2, period by period, for N vehicles.

Per controller period k (PAPER_NOTES "Communication", issue "Closed loop"):

1. every vehicle measures its state (with noise if configured);
2. its observer has run at the plant step over the previous period;
3. the outer loop plans the velocity using the neighbours' plans broadcast at k-1 and the
   inner loop plans tau (or the single loop plans tau, scheme c);
4. tau is held while the true plant is integrated over the period (RK4 substeps), and the
   observers are fed the plant-rate measurements of the period;
5. the plans are broadcast (read by the others from period k+1).

The simulator owns the true plant; agents see only measurements and messages. Every log
array is preallocated; timings of controllers, plant, observers and logging are kept apart.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvdmpc.agent import Agent, AgentStep
from auvdmpc.network import Message, PlanExchange

FloatArray = NDArray[np.float64]


class SimulationAborted(RuntimeError):
    """The state left the model's range (NaN, |theta| near pi/2, ...); the run stops."""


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
    measure: Callable[[int, FloatArray, FloatArray], tuple[FloatArray, FloatArray]] | None = None
    """Sensor model (k, eta, nu) -> measured (eta, nu); None = perfect."""
    measure_fine: Callable[[FloatArray], FloatArray] | None = None
    """Plant-rate velocity sensor for the observers: (n, N, 5) -> noisy copy; None = perfect."""
    current: Callable[[FloatArray], FloatArray] | None = None
    """Earth-frame current at given times -> (len(t), 3); None = no current."""
    progress: Callable[[int, int], None] | None = None
    should_stop: Callable[[], bool] | None = field(default=None)


@dataclass
class ClosedLoopLogs:
    """Preallocated logs of one run (converted to a Dataset by :func:`to_arrays`)."""

    time: FloatArray
    period: FloatArray
    arrays: dict[str, NDArray[Any]]
    periods_done: int = 0
    samples_done: int = 0
    wall_time: float = 0.0
    controller_time: float = 0.0
    plant_time: float = 0.0
    observer_time: float = 0.0
    logging_time: float = 0.0
    complete: bool = False
    reason: str = ""
    stale_events: int = 0


def _allocate(setup: ClosedLoopSetup, n_periods: int, n_log: int) -> ClosedLoopLogs:
    n = len(setup.agents)
    n_obs = len(setup.observer_names)
    nan = np.nan
    arrays: dict[str, NDArray[Any]] = {
        "eta": np.full((n_log, n, 5), nan),
        "nu": np.full((n_log, n, 5), nan),
        "tau": np.full((n_log, n, 5), nan),
        "tau_d": np.full((n_log, n, 5), nan),
        "tau_d_hat": np.zeros((n_log, n, 5)),
        "tau_d_hat_all": np.full((n_obs, n_log, n, 5), nan),
        "eta_ref": np.full((n_log, 5), nan),
        "eta_des": np.full((n_log, n, 5), nan),
        "v_cmd": np.full((n_log, n, 5), nan),
        "qp_time": np.full((n_periods, n, 2), nan),
        "qp_iterations": np.full((n_periods, n, 2), -1, dtype=np.int32),
        "qp_status": np.full((n_periods, n, 2), -1, dtype=np.int8),
        "active_set": np.full((n_periods, n, 2), -1, dtype=np.int32),
        "slack": np.full((n_periods, n), nan),
        "controller_time": np.full((n_periods, n), nan),
        "n_ca_constraints": np.zeros((n_periods, n), dtype=np.int32),
        "stale_neighbours": np.zeros((n_periods, n), dtype=np.int16),
    }
    dt_log = setup.plant_step * setup.log_every
    return ClosedLoopLogs(
        time=np.arange(n_log, dtype=np.float64) * dt_log,
        period=np.arange(n_periods, dtype=np.float64) * setup.controller_period,
        arrays=arrays,
    )


def _record_stats(logs: ClosedLoopLogs, k: int, i: int, step: AgentStep) -> None:
    a = logs.arrays
    for loop, stats in ((0, step.outer_stats), (1, step.inner_stats)):
        if stats is None:
            continue
        a["qp_time"][k, i, loop] = stats.solve_time
        a["qp_iterations"][k, i, loop] = stats.iterations
        a["qp_status"][k, i, loop] = 0 if stats.fallback else 1
        a["active_set"][k, i, loop] = stats.active_set_size
    a["slack"][k, i] = step.slack
    a["controller_time"][k, i] = step.compute_time
    a["n_ca_constraints"][k, i] = step.n_ca_rows
    a["stale_neighbours"][k, i] = len(step.stale_neighbours)


def run_closed_loop(setup: ClosedLoopSetup) -> ClosedLoopLogs:
    """Run the closed loop; never raises for a diverging state (the logs say why it stopped).

    A state that becomes NaN or leaves the model's range (|theta| >= 80 deg, where J of
    eq. (3) is near-singular) stops the run; the logs hold everything up to that point
    with ``complete = False`` and the reason.
    """
    wall_start = time.perf_counter()
    Ts = setup.controller_period
    dt = setup.plant_step
    n_sub = round(Ts / dt)
    n_periods = int(np.floor(setup.duration / Ts + 1e-9))
    total_steps = n_periods * n_sub
    L = setup.log_every
    n_log = -(-total_steps // L)
    n = len(setup.agents)
    logs = _allocate(setup, n_periods, n_log)
    a = logs.arrays
    n_obs = len(setup.observer_names)

    eta = np.array(setup.eta0, dtype=float)
    nu = np.array(setup.nu0, dtype=float)
    buf_eta = np.empty((n_sub, n, 5))
    buf_nu = np.empty((n_sub, n, 5))
    buf_tau_d = np.empty((n_sub, n, 5))
    buf_tau_c = np.empty((n_sub, n, 5))
    est = np.zeros((n, n_obs, n_sub, 5))
    est_prev = np.zeros((n, n_obs, 5))  # estimate valid at the start of the period
    nu_seq = np.empty((n_sub, n, 5))
    eta_seq = np.empty((n_sub, n, 5))
    tau = np.zeros((n, 5))
    v_cmd = np.full((n, 5), np.nan)
    H = setup.horizon
    meas_eta, meas_nu = (eta, nu) if setup.measure is None else setup.measure(0, eta, nu)
    for i, agent in enumerate(setup.agents):
        agent.reset_observers(meas_eta[i], meas_nu[i])
    # Before the first solve every vehicle "broadcasts" that it holds its pose.
    setup.exchange.post(
        [Message(sender=i, stamp=-1, y_plan=np.repeat(eta[i : i + 1], H, axis=0)) for i in range(n)]
    )
    no_candidates = [np.empty(0, dtype=np.intp)] * n
    active = 0 if setup.agents and setup.agents[0].observer is not None else -1

    try:
        for k in range(n_periods):
            if setup.should_stop is not None and setup.should_stop():
                logs.reason = "interrupted"
                break
            t0 = k * Ts
            # 1-3: measure, plan
            c0 = time.perf_counter()
            if setup.measure is not None:
                meas_eta, meas_nu = setup.measure(k, eta, nu)
            else:
                meas_eta, meas_nu = eta, nu
            leader = setup.leader_grid[k + 1 : k + 1 + H]
            candidates = (
                setup.exchange.proximity_candidates(setup.ca_radius)
                if setup.ca_radius > 0
                else no_candidates
            )
            messages: list[Message] = []
            for i, agent in enumerate(setup.agents):
                inbox = [setup.exchange.latest(j) for j in agent.config.neighbours]
                near = [
                    m for j in candidates[i] if (m := setup.exchange.latest(int(j))) is not None
                ]
                step = agent.step(k, meas_eta[i], meas_nu[i], leader, inbox, near)
                tau[i] = step.tau
                v_cmd[i] = step.v_cmd
                messages.append(step.message)
                _record_stats(logs, k, i, step)
                logs.stale_events += len(step.stale_neighbours)
            logs.controller_time += time.perf_counter() - c0
            # 4: integrate the true plant with tau held
            p0 = time.perf_counter()
            current = None
            if setup.current is not None:
                current = setup.current(t0 + dt * np.arange(n_sub + 1, dtype=np.float64))
            setup.plant.advance(
                eta, nu, tau, t0, n_sub, current, buf_eta, buf_nu, buf_tau_d, buf_tau_c
            )
            logs.plant_time += time.perf_counter() - p0
            o0 = time.perf_counter()
            nu_seq[0] = nu
            nu_seq[1:] = buf_nu[:-1]
            eta_seq[0] = eta
            eta_seq[1:] = buf_eta[:-1]
            obs_in = nu_seq if setup.measure_fine is None else setup.measure_fine(nu_seq)
            for i, agent in enumerate(setup.agents):
                agent.observe(obs_in[:, i], tau[i], dt, est[i], eta_seq[:, i])
            logs.observer_time += time.perf_counter() - o0
            # log the samples of this period (state at the start of each logged step)
            l0 = time.perf_counter()
            g0 = k * n_sub
            first = (-g0) % L
            js = np.arange(first, n_sub, L)
            if js.size:
                rows = (g0 + js) // L
                a["eta"][rows] = eta_seq[js]
                a["nu"][rows] = nu_seq[js]
                a["tau"][rows] = tau[None]
                a["tau_d"][rows] = buf_tau_d[js]
                a["v_cmd"][rows] = v_cmd[None]
                # estimate valid at t_j: output of the update of step j-1
                for o in range(n_obs):
                    e_start = np.concatenate([est_prev[None, :, o], est[:, o, :-1].swapaxes(0, 1)])
                    a["tau_d_hat_all"][o, rows] = e_start[js]
                if active >= 0:
                    a["tau_d_hat"][rows] = a["tau_d_hat_all"][active, rows]
                logs.samples_done = int(rows[-1]) + 1
            est_prev[:] = est[:, :, -1]
            eta = buf_eta[-1].copy()
            nu = buf_nu[-1].copy()
            setup.exchange.post(messages)
            logs.periods_done = k + 1
            logs.logging_time += time.perf_counter() - l0
            bad = ~np.isfinite(eta).all(axis=1) | ~np.isfinite(nu).all(axis=1)
            if bad.any():
                raise SimulationAborted(
                    f"state of AUV {int(np.flatnonzero(bad)[0]) + 1} became NaN "
                    f"at t = {t0 + Ts:.2f} s"
                )
            steep = np.abs(eta[:, 3]) >= np.deg2rad(80.0)
            if steep.any():
                i = int(np.flatnonzero(steep)[0])
                raise SimulationAborted(
                    f"AUV {i + 1} pitched to {np.rad2deg(eta[i, 3]):.1f} deg "
                    f"at t = {t0 + Ts:.2f} s "
                    "(|theta| >= 80 deg: J of eq. (3) is near-singular)"
                )
            if setup.progress is not None:
                setup.progress(k + 1, n_periods)
        else:
            logs.complete = True
    except SimulationAborted as exc:
        logs.reason = str(exc)
    except KeyboardInterrupt:
        logs.reason = "interrupted (Ctrl-C)"
    # desired poses at the logged times (reference + offsets); cheap, vectorised
    ns = logs.samples_done
    ref = setup.reference_at(np.asarray(logs.time[:ns], dtype=np.float64))
    a["eta_ref"][:ns] = ref
    a["eta_des"][:ns] = ref[:, None, :] + setup.offsets[None, :, :]
    logs.wall_time = time.perf_counter() - wall_start
    return logs


def trim(logs: ClosedLoopLogs) -> tuple[FloatArray, FloatArray, dict[str, NDArray[Any]]]:
    """The logged part of an (possibly incomplete) run: time, period and arrays."""
    ns = logs.samples_done
    npd = logs.periods_done
    out: dict[str, NDArray[Any]] = {}
    for name, arr in logs.arrays.items():
        if name == "tau_d_hat_all":
            out[name] = arr[:, :ns]
        elif arr.shape[0] == logs.period.size and name in (
            "qp_time",
            "qp_iterations",
            "qp_status",
            "active_set",
            "slack",
            "controller_time",
            "n_ca_constraints",
            "stale_neighbours",
        ):
            out[name] = arr[:npd]
        else:
            out[name] = arr[:ns]
    return logs.time[:ns], logs.period[:npd], out


__all__: Sequence[str] = [
    "ClosedLoopLogs",
    "ClosedLoopSetup",
    "SimulationAborted",
    "run_closed_loop",
    "trim",
]
