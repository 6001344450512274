"""Scheme (c): the standard single-loop DMPC (docs/decisions.md "Simulation").

One prediction model for ``x = [eta; nu; tau(k-1)]`` (15 states) with the force
increments as inputs and no disturbance estimate: ``nu(k+1) = A nu + B tau(k)`` as (34)
with C*, D* frozen at the current nu, ``eta(k+1) = eta + Ts J_l nu(k)`` with J along the
vehicle's previous plan (or frozen), a linear time-varying condensed model
(:func:`auvdmpc.mpc.prediction.single_loop_prediction`). The cost is (30) on the
positions/attitudes with the outer loop's Q_f, Q_n and R_i2 on the force increments; the
force bounds (38)-(39) are hard, the velocity bounds (24) soft on the predicted nu (one
shared slack, exact penalty), collision avoidance exactly as in the outer loop.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvdmpc.mpc.core import (
    LoopCore,
    LoopMemory,
    SolveOutcome,
    check_loop_arguments,
    checked_shape,
    shift_and_hold,
    shifted,
    slack_at,
    solve_safely,
    usable,
    warm_vector,
)
from auvdmpc.mpc.inner_loop import velocity_model
from auvdmpc.mpc.prediction import (
    chain_over_velocity_kernel,
    free_response_error,
    lti_kernel,
)
from auvdmpc.mpc.qp import QPSolver, SolveStats, weighted_gram
from auvdmpc.mpc.safety import SafetyAction, SafetyLayer, robust_rows, safety_layer
from auvdmpc.mpc.settings import SingleLoopSettings
from auvdmpc.mpc.soft import SoftRows, grouped_rows, soft_problem, with_worst_slack
from auvdmpc.mpc.terms import Neighbour, TrackingTerms, collision_rows, stack_others
from auvdmpc.vehicle.model import coriolis_form_code, kinematics_matrix
from auvdmpc.vehicle.parameters import VehicleParameters

FloatArray = NDArray[np.float64]

#: Bound once: an enum member costs an attribute lookup through its class.
_NO_ACTION = SafetyAction.NONE

#: Robust form: the constraint samples whose velocity rows (24) get a slack each; the
#: rows after them share one. The next period's velocity depends on the first, and the
#: first stays feasible from period to period when the second held (docs/safety.md
#: "Scheme (c)"); rows farther ahead that cannot hold relax neither.
SEPARATE_VELOCITY_LEADS = 2


@dataclass(slots=True, eq=False)
class SingleResult:
    """Result of one single-loop solve (a plain record, as :class:`SolveStats`)."""

    tau: FloatArray
    """Applied force tau(k), shape (5,); satisfies (38)-(39)."""
    y_plan: FloatArray
    """Predicted outputs eta(k+l|k), l = 1..Np, shape (Np, 5): the message to neighbours."""
    tau_plan: FloatArray
    """Planned forces tau(k+l|k), l = 0..Np-1, shape (Np, 5)."""
    stats: SolveStats
    """Solver statistics; ``slack`` is the collision slack (m)."""
    nu_plan: FloatArray
    """Predicted velocities nu(k+l|k), l = 1..Np, shape (Np, 5)."""
    velocity_slack: float
    """Slack used by the soft velocity bounds (24) [m/s or rad/s]."""
    n_ca_rows: int
    """Number of collision-avoidance rows in this QP."""
    safety: SafetyAction = SafetyAction.NONE
    """What the safety layer did (robust form; scheme (c) has no braking plan, so
    :attr:`~auvdmpc.mpc.safety.SafetyAction.BEST_EFFORT` at most, docs/safety.md)."""


class SingleLoop(LoopCore):
    """Standard single-loop DMPC of one vehicle (scheme (c)); see the module docstring.

    Parameters
    ----------
    settings : SingleLoopSettings
        Usually :meth:`SingleLoopSettings.from_loops` of the dual-loop settings.
    params : VehicleParameters
        Nominal model (C*, D* at the current nu, M*).
    solver : QPSolver
        QP backend, one per controller.
    """

    settings: SingleLoopSettings

    def __init__(
        self, settings: SingleLoopSettings, params: VehicleParameters, solver: QPSolver
    ) -> None:
        check_loop_arguments(settings, SingleLoopSettings, solver, params)
        s = settings
        self.params = params
        self._packed = params.packed()
        self._form = coriolis_form_code(params)
        # the whole QP is built at every solve (no split, nothing lazy)
        self._set_up_core(s, solver, (s.tau_min, s.tau_max), split=False)
        Np = s.Np
        self._terms = TrackingTerms(Np, np.array(s.Q_f), np.array(s.Q_n))
        samples = (
            np.arange(Np)
            if s.constraint_sample_indices is None
            else np.array(s.constraint_sample_indices)
        )
        self._velocity_samples = samples
        lo, hi = s.velocity_rows_bounds
        # the bounds of the rows at the constraint samples (the tube grows with the lead)
        self._u_min, self._u_max = lo[samples], hi[samples]
        # robust form: the first samples' rows get a slack each (docs/safety.md "Scheme (c)")
        separate = SEPARATE_VELOCITY_LEADS if s.collision.robust else 0
        self._separate_velocity_leads = min(separate, samples.shape[0] - 1)
        n_z = self._n_z
        self._zero5 = np.zeros(5)
        self._B = np.zeros((10, 5))
        self._B[5:] = np.eye(5)
        self._C = np.hstack([np.eye(5), np.zeros((5, 5))])
        self._A = np.empty((10, 10))
        self._D = np.empty(10)
        self._vel_phi = np.empty((Np + 1, 5, 10))
        self._vel_offset = np.empty((Np + 1, 5))
        self._phi_eta = np.empty((Np, 5, 15))
        self._no_offset = np.zeros((Np, 5))
        self._work = np.empty((Np * 5, n_z))
        self._error = np.empty(Np * 5)
        self._row_weight = np.empty(Np * 5)
        self._position_margin = 0.0
        col = s.collision
        self.safety: SafetyLayer | None = None
        if col.robust:
            # no commitment rows here: the neighbours' radii are the reachable ones
            # (docs/safety.md "Scheme (c)")
            reach_only = dataclasses.replace(col, commitment=0.0)
            self.safety = safety_layer(s.Ts, s.dv_min, s.dv_max, s.u_min, s.u_max, Np, reach_only)
        self.reset()

    def set_position_margin(self, margin: float) -> None:
        """Add ``margin`` [m] to every collision row from the next solve on (0: eqs. (26)-(28)).

        The vehicle's own position uncertainty (docs/navigation.md "Collision margins").
        """
        self._position_margin = float(margin)

    def reset(self) -> None:
        """Forget the previous plan (next solve: frozen J, no warm start)."""
        super().reset()
        self._prev_y_plan: FloatArray | None = None
        self._plan_from_qp = False

    def memory(self) -> LoopMemory:
        """A copy of what the loop keeps of its last solve (its output plan too)."""
        y_plan = self._prev_y_plan
        return (
            super()
            .memory()
            ._replace(y_plan=None if y_plan is None else y_plan.copy(), from_qp=self._plan_from_qp)
        )

    def restore(self, memory: LoopMemory, steps: int) -> None:
        """As :meth:`LoopCore.restore`; the output plan is shifted too."""
        super().restore(memory, steps)
        y_plan = memory.y_plan
        self._prev_y_plan = None if y_plan is None else shifted(y_plan, steps)
        self._plan_from_qp = memory.from_qp

    def _targets(
        self, eta: FloatArray, y_f: FloatArray | None, neighbours: Sequence[Neighbour]
    ) -> tuple[FloatArray, FloatArray]:
        """Combined weight (5,) and target (Np, 5) of the tracking terms of (30)."""
        weight, weighted = self._terms.combine(eta, y_f, neighbours)
        # weight 0: no term of (30) on this output (no leader, no neighbour heard)
        target = np.divide(weighted, weight, out=np.zeros_like(weighted), where=weight > 0)
        return weight, target

    def solve(
        self,
        eta: ArrayLike,
        nu: ArrayLike,
        tau_prev: ArrayLike,
        y_f: ArrayLike | None,
        neighbours: Sequence[Neighbour] = (),
        others: Sequence[ArrayLike] | FloatArray = (),
        *,
        ages: NDArray[np.int64] | None = None,
        position_bounds: FloatArray | None = None,
    ) -> SingleResult:
        """Solve the single-loop QP at time k (``ages``, ``position_bounds``: as
        :meth:`auvdmpc.mpc.outer_loop.OuterLoop.solve`).

        Parameters
        ----------
        eta, nu, tau_prev : array_like, shape (5,)
            Current pose, body velocity and previous force tau(k-1).
        y_f : array_like, shape (Np, 5), or None
            ``eta_r + r_if`` at k+1..k+Np; None without the leader's term.
        neighbours : sequence of (y_j, r_ij, a_ij)
            As :meth:`auvdmpc.mpc.outer_loop.OuterLoop.solve`.
        others : sequence of array_like, shape (Np, 3), or ndarray, shape (n_o, Np, 3)
            Nominal positions of every vehicle that might come within r_d.

        Returns
        -------
        SingleResult

        Raises
        ------
        ValueError
            For arguments of the wrong shape or with non-finite values.
        """
        s = self.settings
        Np = s.Np
        n_z = self._n_z
        eta = checked_shape("eta", eta, (5,))
        nu = checked_shape("nu", nu, (5,))
        tau_prev = checked_shape("tau_prev", tau_prev, (5,))
        y_f = None if y_f is None else checked_shape("y_f", y_f, (Np, 5))
        weight, target = self._targets(eta, y_f, neighbours)
        others_arr = stack_others(others, Np)

        # Prediction: velocities (34), then the poses along the nominal J.
        vel_gamma = self._velocity_prediction(nu)
        nominal = self._nominal(eta)
        gamma_eta = np.empty((Np, 5, n_z))
        chain_over_velocity_kernel(
            nominal, s.Ts, self._vel_phi, vel_gamma, self._phi_eta, gamma_eta
        )
        x0 = np.concatenate([eta, nu, tau_prev])
        free = np.empty((Np, 5))
        H, f = self._cost(x0, target, weight, free, gamma_eta)

        # Soft rows: velocity bounds (24) on nu(k+i+1|k), collision avoidance (26)-(28).
        nu_gamma = vel_gamma[1:]
        nu_free = np.einsum("lrc,c->lr", self._vel_phi[1:], x0[5:])
        velocity_rows = self._velocity_rows(nu_gamma, nu_free)
        collision, radii, n_ca = self._collision(others_arr, free, gamma_eta, ages, position_bounds)
        result, v_slack = self._solve_qp(H, f, tau_prev, collision, velocity_rows)

        # Plans: from the decision, or the fallback (shifted previous plan).
        if result.ok:
            z = result.z
            tau_plan = tau_prev + (self._basis.cumulative @ z).reshape(Np, 5)
            self._clip(tau_plan[0], tau_prev)
            y_plan = free + (gamma_eta.reshape(Np * 5, n_z) @ z).reshape(Np, 5)
            nu_plan = nu_free + (nu_gamma.reshape(Np * 5, n_z) @ z).reshape(Np, 5)
        else:
            tau_plan, y_plan, nu_plan = self._fallback_plan(eta, nu, tau_prev, nominal)
        stats = self._conclude(result, tau_plan)
        self._plan_from_qp = result.ok
        self._prev_y_plan = y_plan
        action = _NO_ACTION
        if self.safety is not None and radii is not None:
            slack = result.slack if result.ok else math.inf
            action = self.safety.backup(slack, eta, None, y_plan, others_arr, radii)[0].action
        return SingleResult(
            tau_plan[0].copy(), y_plan, tau_plan, stats, nu_plan, v_slack, n_ca, action
        )  # fmt: skip

    def _solve_qp(
        self,
        H: FloatArray,
        f: FloatArray,
        tau_prev: FloatArray,
        collision: tuple[SoftRows, ...],
        velocity: tuple[SoftRows, ...],
    ) -> tuple[SolveOutcome, float]:
        """The whole QP with the bounds (38)-(39) and the soft rows (the collision blocks,
        then the velocity blocks), solved by the backend. Returns the outcome (its slack:
        the largest collision slack) and the largest velocity slack."""
        n_z = self._n_z
        bl, bu = self._bounds.row_bounds(tau_prev)
        b = self._bounds
        soft = (*collision, *velocity)
        problem, slack_index = soft_problem(H, f, b.z_lower, b.z_upper, b.A, bl, bu, soft)
        self._last_problem = problem
        warm = warm_vector(problem, self._warm_start(), n_z)
        solution = solve_safely(self._solver, problem, warm)
        x = solution.x
        ok = usable(solution, problem) and x is not None
        z = np.empty(0) if x is None or not ok else x[:n_z].copy()
        outcome = SolveOutcome(
            ok,
            solution.status,
            solution.iterations,
            solution.solve_time,
            solution.active_set_size,
            z,
            max(slack_at(x, i) for i in slack_index[: len(collision)])
            if ok and x is not None
            else 0.0,
        )
        if not ok or x is None:
            return outcome, 0.0
        return outcome, max(slack_at(x, i) for i in slack_index[len(collision) :])

    def _velocity_prediction(self, nu: FloatArray) -> FloatArray:
        """Model (34) at the current nu and its prediction; returns Gamma (Np + 1, 5, n_z)
        of the velocities (Phi in ``self._vel_phi``)."""
        s = self.settings
        velocity_model(self._packed, nu, self._zero5, s.Ts, self._form, self._A, self._D)
        self._B[:5] = self._A[:5, 5:]
        vel_gamma = np.empty((s.Np + 1, 5, self._n_z))
        lti_kernel(
            self._A,
            self._B,
            self._C,
            self._D,
            self._basis.input_of_column,
            self._basis.values,
            self._vel_phi,
            vel_gamma,
            self._vel_offset,
        )
        return vel_gamma

    def _nominal(self, eta: FloatArray) -> FloatArray:
        """Poses J is evaluated at: eta(k), then the previous plan (``jacobian='plan'``,
        when it came from a QP) or eta(k) throughout (docs/decisions.md "Outer loop")."""
        nominal = np.empty((self.settings.Np, 5))
        nominal[0] = eta
        if (
            self.settings.jacobian == "plan"
            and self._plan_from_qp
            and self._prev_y_plan is not None
        ):
            nominal[1:] = self._prev_y_plan[1:]
        else:
            nominal[1:] = eta
        return nominal

    def _cost(
        self,
        x0: FloatArray,
        target: FloatArray,
        weight: FloatArray,
        free: FloatArray,
        gamma_eta: FloatArray,
    ) -> tuple[FloatArray, FloatArray]:
        """H and f of (30) with R on the increments; fills ``free`` (the poses for z = 0).

        Raises
        ------
        ValueError
            When the prediction or the targets are not finite.
        """
        n_z = self._n_z
        free_response_error(
            self._phi_eta, self._no_offset, x0, target, weight, 0, free, self._error,
            self._row_weight,
        )  # fmt: skip
        H = np.empty((n_z, n_z))
        f = np.empty(n_z)
        gamma2 = gamma_eta.reshape(-1, n_z)
        if not weighted_gram(gamma2, self._row_weight, self._error, self._R, self._work, H, f):
            raise ValueError("eta, nu, tau_prev, y_f, neighbours: expected finite values")
        return H, f

    def _velocity_rows(self, nu_gamma: FloatArray, nu_free: FloatArray) -> tuple[SoftRows, ...]:
        """The soft velocity bounds (24) at the constraint samples: one block with one
        shared slack; in the robust form the rows of the first
        :data:`SEPARATE_VELOCITY_LEADS` samples get a slack each (docs/safety.md "Scheme
        (c)"), so that rows farther ahead that cannot hold do not relax them."""
        n_z = self._n_z
        g_v = nu_gamma[self._velocity_samples]
        f_v = nu_free[self._velocity_samples]
        lo, hi = self._u_min - f_v, f_v - self._u_max
        first = self._separate_velocity_leads
        own = tuple(self._velocity_block(g_v[l], lo[l], hi[l]) for l in range(first))
        rest = self._velocity_block(g_v[first:].reshape(-1, n_z), lo[first:], hi[first:])
        return (*own, rest)

    def _velocity_block(self, gamma: FloatArray, lo: FloatArray, hi: FloatArray) -> SoftRows:
        """``lo <= gamma z`` and ``gamma z <= -hi`` as one soft block (one slack)."""
        s = self.settings
        return SoftRows(
            np.vstack([gamma, -gamma]),
            np.concatenate([lo.ravel(), hi.ravel()]),
            s.velocity_penalty,
            s.velocity_slack_weight,
        )

    def _collision(
        self,
        others: FloatArray,
        free: FloatArray,
        gamma_eta: FloatArray,
        ages: NDArray[np.int64] | None,
        position_bounds: FloatArray | None,
    ) -> tuple[tuple[SoftRows, ...], FloatArray | None, int]:
        """Collision rows (26)-(28) as one soft block, or the robust rows (docs/safety.md),
        one block per neighbour and one of them all (:func:`with_worst_slack`); their radii
        and their number; around the previous plan shifted (or the free response before the
        first plan), exactly as in the outer loop."""
        s = self.settings
        col = s.collision
        if not (col.enabled and others.shape[0]):
            return (self._no_rows,), None, 0
        if self._prev_y_plan is not None:
            own = np.empty((s.Np, 3))
            shift_and_hold(own, self._prev_y_plan, 1)
        else:
            own = free[:, :3].copy()
        radii = None
        if self.safety is not None:
            n_z = gamma_eta.shape[2]
            A_ca = np.empty((others.shape[0] * s.Np, n_z))
            lower = np.empty(others.shape[0] * s.Np)
            slack_of_row = np.empty(others.shape[0] * s.Np, dtype=np.int64)
            n_ca, radii = robust_rows(
                self.safety, own, others, ages, position_bounds, free, gamma_eta, A_ca, lower,
                self._position_margin, slack_of_row=slack_of_row,
            )  # fmt: skip
            if n_ca == 0:
                return (self._no_rows,), radii, 0
            both = with_worst_slack(A_ca[:n_ca], lower[:n_ca], slack_of_row[:n_ca])
            return grouped_rows(*both, col.penalty, col.slack_weight), radii, n_ca
        A_ca, lower = collision_rows(own, others, free, gamma_eta, col, self._position_margin)
        return (SoftRows(A_ca, lower, col.penalty, col.slack_weight),), radii, lower.shape[0]

    def _fallback_plan(
        self, eta: FloatArray, nu: FloatArray, tau_prev: FloatArray, nominal: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Shifted previous force plan, else tau(k-1) held; clipped; outputs simulated."""
        s = self.settings
        Np = s.Np
        tau_plan = self._held_plan(tau_prev)
        y_plan = np.empty((Np, 5))
        nu_plan = np.empty((Np, 5))
        pose = eta.copy()
        state = np.zeros(10)
        state[:5] = nu
        # Rare path (solver failure): a plain simulation of the prediction model.
        for l in range(Np):
            pose = pose + s.Ts * kinematics_matrix(nominal[l]) @ state[:5]
            state[5:] = tau_plan[l]
            state = self._A @ state
            y_plan[l] = pose
            nu_plan[l] = state[:5]
        return tau_plan, y_plan, nu_plan
