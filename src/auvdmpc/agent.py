"""One vehicle's on-board stack: disturbance observer, outer and inner MPC (Figure 2).

An :class:`Agent` is the unit a real vehicle would run. It knows only its own nominal
model, its own measurements and the messages it receives (the virtual leader's reference
and neighbours' plans); it never sees the true plant or another agent's state. Given a
measurement and its inbox it returns the force to apply and the message to broadcast.

Schemes (PAPER_NOTES "Simulation"):

* ``a``/``b``: FTESO + dual loop; the outer loop (eqs. 18-33) plans the velocity, the inner
  loop (eqs. 34-42) plans tau with the disturbance estimate fed forward. Scheme (a) uses
  Laguerre parameterisation (eqs. 43-53) in both loops, (b) standard increments.
* ``c``: the standard single-loop DMPC (no observer).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from auvdmpc.mpc import InnerLoop, OuterLoop, SingleLoop, SolveStats
from auvdmpc.network import Message, shift_plan
from auvdmpc.observers import DisturbanceObserver

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AgentConfig:
    """What one vehicle knows about its place in the fleet (never another's state)."""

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
    scheme: str
    """``a``, ``b`` or ``c``."""


@dataclass
class AgentStep:
    """What one controller period of one vehicle produced (for logging)."""

    tau: FloatArray
    message: Message
    v_cmd: FloatArray
    outer_stats: SolveStats
    inner_stats: SolveStats | None
    slack: float
    n_ca_rows: int
    compute_time: float
    stale_neighbours: tuple[int, ...] = field(default=())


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
        if config.scheme in ("a", "b"):
            if outer is None or inner is None:
                raise ValueError(f"scheme {config.scheme!r} needs an outer and an inner loop")
        elif config.scheme == "c":
            if single is None:
                raise ValueError("scheme 'c' needs a single-loop controller")
        else:
            raise ValueError(f"scheme: expected 'a', 'b' or 'c', got {config.scheme!r}")
        self.config = config
        self.observer = observer
        self.shadow_observers = tuple(shadow_observers)
        self.outer = outer
        self.inner = inner
        self.single = single
        self.tau_prev = np.zeros(5) if tau0 is None else np.array(tau0, dtype=float)
        self.v_prev = np.zeros(5)

    # -- plant rate -----------------------------------------------------------------------
    @property
    def observers(self) -> tuple[DisturbanceObserver, ...]:
        """The active observer first (if any), then the shadow observers."""
        active = () if self.observer is None else (self.observer,)
        return active + self.shadow_observers

    def reset_observers(self, eta: FloatArray, nu: FloatArray) -> None:
        """Initialise every observer from the first measurement (z1_hat = z1(0))."""
        for obs in self.observers:
            obs.reset(eta, nu)

    def observe(
        self,
        nu_seq: FloatArray,
        tau: FloatArray,
        dt: float,
        out: FloatArray,
        eta_seq: FloatArray | None = None,
    ) -> None:
        """Run every observer over one period of plant-rate measurements.

        ``nu_seq`` (and ``eta_seq``, needed when the nominal restoring forces g* are not
        zero) hold the measurements at the start of each plant step, shape (n_steps, 5).
        ``out`` has shape (n_observers, n_steps, 5) and receives each observer's estimate
        after each step (row j: the estimate for the end of step j).
        """
        for o, obs in enumerate(self.observers):
            obs.run(nu_seq, tau, dt, eta_seq=eta_seq, out=out[o])

    @property
    def tau_d_hat(self) -> FloatArray:
        """Disturbance estimate fed forward (zero without an observer)."""
        if self.observer is None:
            return np.zeros(5)
        return self.observer.tau_d_hat

    # -- controller rate ------------------------------------------------------------------
    def _neighbour_plans(
        self, k: int, inbox: Sequence[Message | None]
    ) -> tuple[list[tuple[FloatArray, FloatArray, float]], tuple[int, ...]]:
        """(y_j shifted to k+1..k+Np, r_ij, a_ij) per neighbour heard, and the stale ones."""
        cfg = self.config
        plans: list[tuple[FloatArray, FloatArray, float]] = []
        stale: list[int] = []
        for n, msg in enumerate(inbox):
            if msg is None:
                stale.append(cfg.neighbours[n])
                continue
            age = k - msg.stamp
            if age > 1:
                stale.append(cfg.neighbours[n])
            plans.append(
                (shift_plan(msg.y_plan, age), cfg.neighbour_offsets[n], cfg.neighbour_weights[n])
            )
        return plans, tuple(stale)

    @staticmethod
    def _others(k: int, proximity: Sequence[Message]) -> list[FloatArray]:
        return [shift_plan(m.y_plan, k - m.stamp)[:, :3] for m in proximity]

    def step(
        self,
        k: int,
        eta: FloatArray,
        nu: FloatArray,
        leader_plan: FloatArray | None,
        inbox: Sequence[Message | None],
        proximity: Sequence[Message],
    ) -> AgentStep:
        """One controller period (Figure 2).

        Parameters
        ----------
        k
            Period index.
        eta, nu
            This vehicle's measured pose and velocity.
        leader_plan
            The virtual leader's eta_r(k+1..k+Np), (Np, 5), or None if not heard.
        inbox
            Latest message from each graph neighbour (None if never received), in the
            order of ``config.neighbours``.
        proximity
            Latest messages of the vehicles that may come within r_d (collision avoidance).
        """
        start = time.perf_counter()
        cfg = self.config
        y_f = None if leader_plan is None or not cfg.hears_leader else leader_plan + cfg.offset
        neighbours, stale = self._neighbour_plans(k, inbox)
        others = self._others(k, proximity)
        inner_stats: SolveStats | None = None
        if cfg.scheme == "c":
            assert self.single is not None
            res = self.single.solve(eta, nu, self.tau_prev, y_f, neighbours, others)
            tau = res.tau
            y_plan = res.y_plan
            outer_stats = res.stats
            v_cmd = np.full(5, np.nan)
            n_ca = res.n_ca_rows
        else:
            assert self.outer is not None and self.inner is not None
            out = self.outer.solve(eta, self.v_prev, y_f, neighbours, others)
            n_inner = self.inner.settings.Np
            # PAPER_NOTES "Outer loop", last bullet: nu(k+l|k) tracks v(k+l-1|k).
            v_plan = out.v_plan
            if v_plan.shape[0] >= n_inner:
                v_ref = v_plan[:n_inner]
            else:
                v_ref = np.vstack([v_plan, np.repeat(v_plan[-1:], n_inner - v_plan.shape[0], 0)])
            inn = self.inner.solve(nu, self.tau_prev, self.tau_d_hat, v_ref)
            tau = inn.tau
            y_plan = out.y_plan
            outer_stats = out.stats
            inner_stats = inn.stats
            v_cmd = out.v_cmd
            n_ca = out.n_ca_rows
            self.v_prev = v_cmd.copy()
        self.tau_prev = tau.copy()
        msg = Message(sender=cfg.index, stamp=k, y_plan=y_plan)
        return AgentStep(
            tau=tau,
            message=msg,
            v_cmd=v_cmd,
            outer_stats=outer_stats,
            inner_stats=inner_stats,
            slack=float(outer_stats.slack),
            n_ca_rows=int(n_ca),
            compute_time=time.perf_counter() - start,
            stale_neighbours=stale,
        )
