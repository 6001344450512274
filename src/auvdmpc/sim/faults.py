"""Faults the simulator injects (docs/faults.md): actuators, sensors, QPs.

Communication faults live in :mod:`auvdmpc.network` (they act on message delivery). The
ones here act on the true plant's input, on what the sensors report, and on the QP
backends of one vehicle. Every fault takes effect at the first controller period that
starts at or after its time (tau is held over a period, docs/decisions.md "Simulation"), and
every random draw comes from the scenario seed (:class:`auvdmpc.sim.build.Seeds`).

* :class:`Actuators`: a degraded actuator delivers at most ``fraction`` of its bound
  (the plant clips the commanded force); a stopped vehicle gets tau = 0 and drifts.
* :class:`Sensors`: white noise on the pose and velocity (USBL-like), and a position
  dropout window during which the last valid position fix is held, or dead-reckoned
  from the measured velocity and attitude (eq. (3)).
* :class:`FailingSolver`: a QP backend that reports failure at chosen periods, so the
  controllers' fallback (shifted previous plan) is exercised and counted.
* :class:`FaultSchedule`: what happens to the agents at each period (stops, degraded
  bounds told to the controller, armed QP failures).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from auvdmpc.agent import Agent
from auvdmpc.environment import SensorNoise
from auvdmpc.mpc import InnerLoop, QpProblem, QpSolution, QPSolver, SingleLoop
from auvdmpc.vehicle.model import kinematics_matrix

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Solver status reported by an injected failure.
INJECTED_STATUS = "injected_failure"


def first_period_at(t: float, controller_period: float) -> int:
    """Index of the first controller period starting at or after time ``t``."""
    if not t >= 0:
        raise ValueError(f"t: expected a time >= 0 s, got {t!r}")
    if not controller_period > 0:
        raise ValueError(f"controller_period: expected > 0 s, got {controller_period!r}")
    return int(np.ceil(t / controller_period - 1e-9))


@dataclass(frozen=True)
class Degradation:
    """An actuator of one AUV reduced to ``fraction`` of its bounds from ``period`` on.

    Attributes
    ----------
    auv
        0-based vehicle index.
    dof
        Index into tau = [X, Y, Z, M, N].
    fraction
        Remaining fraction of both bounds tau_min, tau_max of (39), in [0, 1].
    period
        First controller period with the fault.
    controller_told
        Whether the vehicle's controller is given the reduced bounds.
    """

    auv: int
    dof: int
    fraction: float
    period: int
    controller_told: bool

    def __post_init__(self) -> None:
        if not 0 <= self.dof <= 4:
            raise ValueError(f"dof: expected 0..4, got {self.dof}")
        if not 0.0 <= self.fraction <= 1.0:
            raise ValueError(f"fraction: expected a value in [0, 1], got {self.fraction!r}")


class Actuators:
    """The true actuators of the fleet: what the plant receives for a commanded tau.

    Parameters
    ----------
    tau_min, tau_max
        Nominal bounds (39), 5-vectors.
    n_auv
        Number of vehicles.
    degradations
        Degraded actuators.
    stops
        (auv, period) pairs: every actuator of that AUV delivers 0 from that period on.
    """

    def __init__(
        self,
        tau_min: Sequence[float],
        tau_max: Sequence[float],
        n_auv: int,
        degradations: Sequence[Degradation] = (),
        stops: Sequence[tuple[int, int]] = (),
    ) -> None:
        lo = np.asarray(tau_min, dtype=float)
        hi = np.asarray(tau_max, dtype=float)
        if lo.shape != (5,) or hi.shape != (5,):
            raise ValueError(f"tau_min, tau_max: expected 5-vectors, got {lo.shape}, {hi.shape}")
        self.tau_min = lo
        self.tau_max = hi
        self.n_auv = n_auv
        self.degradations = tuple(degradations)
        for d in self.degradations:
            if not 0 <= d.auv < n_auv:
                raise ValueError(f"degradations: auv index {d.auv} outside 0..{n_auv - 1}")
        self.stop_period = np.full(n_auv, np.iinfo(np.int64).max, dtype=np.int64)
        for auv, period in stops:
            if not 0 <= auv < n_auv:
                raise ValueError(f"stops: auv index {auv} outside 0..{n_auv - 1}")
            self.stop_period[auv] = min(self.stop_period[auv], period)
        self._lower = np.repeat(lo[None, :], n_auv, axis=0)
        self._upper = np.repeat(hi[None, :], n_auv, axis=0)

    def begin_period(self, k: int) -> list[Degradation]:
        """Apply the degradations that start at period ``k``; return them."""
        started = [d for d in self.degradations if d.period == k]
        for d in started:
            self._lower[d.auv, d.dof] = d.fraction * self.tau_min[d.dof]
            self._upper[d.auv, d.dof] = d.fraction * self.tau_max[d.dof]
        return started

    def bounds(self, auv: int) -> tuple[FloatArray, FloatArray]:
        """The true bounds (tau_min, tau_max) of AUV ``auv`` now (copies)."""
        return self._lower[auv].copy(), self._upper[auv].copy()

    def apply(self, k: int, tau_cmd: FloatArray) -> FloatArray:
        """The force the plant gets at period ``k``: clipped to the true bounds, 0 if stopped."""
        applied = np.clip(tau_cmd, self._lower, self._upper)
        applied[self.stop_period <= k] = 0.0
        return applied


class FailingSolver:
    """A QP backend that reports a failure whenever its period is in ``periods``.

    Parameters
    ----------
    solver
        The backend that solves every other QP.
    periods
        Controller periods whose QPs fail (``period`` is set by :class:`FaultSchedule`).
    """

    def __init__(self, solver: QPSolver, periods: frozenset[int]) -> None:
        if not callable(getattr(solver, "solve", None)):
            raise ValueError(f"solver: expected an object with a solve method, got {solver!r}")
        self.name = f"{solver.name} (failing at {len(periods)} periods)"
        self._solver = solver
        self._periods = periods
        self.period = -1
        """Current controller period."""
        self.injected = 0
        """Failures reported so far."""

    def solve(self, problem: QpProblem, warm_start: FloatArray | None = None) -> QpSolution:
        """Solve with the wrapped backend, or report an injected failure."""
        if self.period in self._periods:
            self.injected += 1
            return QpSolution(None, False, INJECTED_STATUS, -1, 0.0, -1)
        return self._solver.solve(problem, warm_start)


class FaultSchedule:
    """What the faults do to the agents at the start of every period.

    Parameters
    ----------
    actuators
        The true actuators (degradations and stops).
    failing_solvers
        The QP wrappers whose period is set each period.
    rebuild
        ``rebuild(auv, tau_min, tau_max)`` -> the vehicle's inner (or single) loop with new
        force bounds, for the degradations the controller is told about.
    """

    def __init__(
        self,
        actuators: Actuators,
        failing_solvers: Sequence[FailingSolver] = (),
        rebuild: Callable[[int, FloatArray, FloatArray], InnerLoop | SingleLoop] | None = None,
    ) -> None:
        self.actuators = actuators
        self.failing_solvers = tuple(failing_solvers)
        self._rebuild = rebuild
        if rebuild is None and any(d.controller_told for d in actuators.degradations):
            raise ValueError("rebuild: required when a degradation is told to the controller")

    @property
    def injected_failures(self) -> int:
        """QP failures injected so far."""
        return sum(s.injected for s in self.failing_solvers)

    def begin_period(self, k: int, agents: Sequence[Agent]) -> None:
        """Stops, degradations (told ones rebuild the controller) and armed QP failures."""
        for solver in self.failing_solvers:
            solver.period = k
        for auv in np.flatnonzero(self.actuators.stop_period == k):
            agents[int(auv)].stop()
        for d in self.actuators.begin_period(k):
            if d.controller_told and not agents[d.auv].stopped:
                assert self._rebuild is not None
                lo, hi = self.actuators.bounds(d.auv)
                agents[d.auv].replace_controller(self._rebuild(d.auv, lo, hi))


class Sensors:
    """What the navigation sensors report: noise, and a position dropout window.

    Parameters
    ----------
    n_auv
        Number of vehicles.
    noise
        Noise on the pose and velocity at the controller period (None: exact).
    fine_noise
        Noise on the plant-rate velocity fed to the observers (None: exact).
    dropout
        ``(first, end)`` periods [first, end) without a position fix, or None.
    dropout_auvs
        Boolean mask of the AUVs that lose their fixes (all when None).
    dead_reckoning
        During a dropout, propagate the position with the measured velocity and attitude
        (eq. (3), forward Euler over each controller period) instead of holding it.
    controller_period
        T_s [s], the step of the dead reckoning.

    Notes
    -----
    During a dropout the x, y, z of the last valid fix (noise included) are held, or
    dead-reckoned: p(k) = p(k-1) + T_s J_p(eta_m(k-1)) u_m(k-1), with J_p the position
    block of J(eta) of eq. (3) and the attitude and velocity measured at k-1 (AHRS and DVL
    keep working). :attr:`fix_age` counts the periods since each AUV's last fix.
    """

    def __init__(
        self,
        n_auv: int,
        noise: SensorNoise | None = None,
        fine_noise: SensorNoise | None = None,
        dropout: tuple[int, int] | None = None,
        dropout_auvs: NDArray[np.bool_] | None = None,
        dead_reckoning: bool = False,
        controller_period: float = 0.5,
    ) -> None:
        self.n_auv = n_auv
        self._noise = noise if noise is not None and noise.enabled else None
        self._fine = fine_noise if fine_noise is not None and fine_noise.enabled else None
        if dropout is not None and not 0 <= dropout[0] < dropout[1]:
            raise ValueError(f"dropout: expected periods 0 <= first < end, got {dropout}")
        if not controller_period > 0:
            raise ValueError(f"controller_period: expected > 0 s, got {controller_period!r}")
        self._dropout = dropout
        mask = np.ones(n_auv, dtype=bool) if dropout_auvs is None else np.asarray(dropout_auvs)
        if mask.shape != (n_auv,):
            raise ValueError(f"dropout_auvs: expected shape ({n_auv},), got {mask.shape}")
        self._mask = mask.astype(bool)
        self._dead_reckoning = bool(dead_reckoning)
        self._Ts = float(controller_period)
        self._last_position = np.full((n_auv, 3), np.nan)
        self._last_eta = np.zeros((n_auv, 5))
        self._last_nu = np.zeros((n_auv, 5))
        self._last_k = -1
        self.fix_age = np.zeros(n_auv, dtype=np.int64)
        """Periods since each AUV's last position fix (0: fresh this period)."""

    @property
    def enabled(self) -> bool:
        """Whether the sensors differ from perfect measurements."""
        return self._noise is not None or self._fine is not None or self._dropout is not None

    def measure(self, k: int, eta: FloatArray, nu: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Measured (eta, nu) of every AUV at period ``k``, shape (N, 5) each (new arrays)."""
        if self._noise is not None:
            eta_m, nu_m = self._noise.apply(eta, nu)
        else:
            eta_m, nu_m = np.array(eta, dtype=float), np.array(nu, dtype=float)
        lost = np.zeros(self.n_auv, dtype=bool)
        if self._dropout is not None and self._dropout[0] <= k < self._dropout[1]:
            lost = self._mask & np.isfinite(self._last_position[:, 0])
        steps = k - self._last_k if self._last_k >= 0 else 0  # 0 when measured again at k
        for i in np.flatnonzero(lost):
            position = self._last_position[i]
            if self._dead_reckoning and steps > 0:
                J = kinematics_matrix(self._last_eta[i])
                position = position + steps * self._Ts * (J[:3, :3] @ self._last_nu[i, :3])
            eta_m[i, :3] = position
        self._last_position[:] = eta_m[:, :3]
        self._last_eta[:] = eta_m
        self._last_nu[:] = nu_m
        self._last_k = k
        self.fix_age[lost] += steps
        self.fix_age[~lost] = 0
        return eta_m, nu_m

    def measure_fine(self, nu_seq: FloatArray) -> FloatArray:
        """Plant-rate velocities (n_steps, N, 5) as the observers see them."""
        if self._fine is None:
            return nu_seq
        flat = nu_seq.reshape(-1, 5)
        return self._fine.apply(np.zeros_like(flat), flat)[1].reshape(nu_seq.shape)
