"""Scheme (c): the standard single-loop DMPC (PAPER_NOTES "Simulation").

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

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvdmpc.mpc.inner_loop import velocity_model
from auvdmpc.mpc.outer_loop import (
    Neighbour,
    TrackingTerms,
    check_loop_arguments,
    checked_shape,
    clip_move,
    collision_rows,
    solve_safely,
    stack_others,
    structure_of,
)
from auvdmpc.mpc.prediction import (
    chain_over_velocity_kernel,
    free_response_error,
    lti_kernel,
)
from auvdmpc.mpc.qp import QPSolver, SoftRows, SolveStats, soft_problem, weighted_gram
from auvdmpc.mpc.settings import SingleLoopSettings
from auvdmpc.mpc.views import ControllerViews
from auvdmpc.vehicle.model import coriolis_form_code, kinematics_matrix
from auvdmpc.vehicle.parameters import VehicleParameters

FloatArray = NDArray[np.float64]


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


class SingleLoop(ControllerViews):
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

    def __init__(
        self, settings: SingleLoopSettings, params: VehicleParameters, solver: QPSolver
    ) -> None:
        check_loop_arguments(settings, SingleLoopSettings, solver, params)
        self.settings = settings
        self.params = params
        self._solver = solver
        s = settings
        Np = s.Np
        self._packed = params.packed()
        self._form = coriolis_form_code(params)
        structure = structure_of(s, (s.tau_min, s.tau_max))
        self._basis, self._bounds = structure.basis, structure.bounds
        self._R, self._shift = structure.R, structure.shift
        self._terms = TrackingTerms(Np, np.array(s.Q_f), np.array(s.Q_n))
        self._du_min = np.array(s.du_min)
        self._du_max = np.array(s.du_max)
        self._tau_min = np.array(s.tau_min)
        self._tau_max = np.array(s.tau_max)
        self._u_min = np.array(s.u_min)
        self._u_max = np.array(s.u_max)
        samples = np.arange(Np) if s.constraint_samples is None else np.array(s.constraint_samples)
        self._velocity_samples = samples
        n_z = self._basis.n_parameters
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
        self._no_rows = SoftRows(np.zeros((0, n_z)), np.zeros(0), 0.0, 1.0)
        # ControllerViews: the whole QP is built at every solve (no split, nothing lazy)
        self._blocks = None
        self._last_inputs = None
        self.reset()

    def reset(self) -> None:
        """Forget the previous plan (next solve: frozen J, no warm start)."""
        self._prev_y_plan: FloatArray | None = None
        self._prev_tau_plan: FloatArray | None = None
        self._prev_z: FloatArray | None = None
        self._plan_from_qp = False
        self._fallbacks = 0
        self._last_problem = None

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
    ) -> SingleResult:
        """Solve the single-loop QP at time k.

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
        n_z = self._basis.n_parameters
        eta = checked_shape("eta", eta, (5,))
        nu = checked_shape("nu", nu, (5,))
        tau_prev = checked_shape("tau_prev", tau_prev, (5,))
        y_f = None if y_f is None else checked_shape("y_f", y_f, (Np, 5))
        weight, target = self._targets(eta, y_f, neighbours)
        others_arr = stack_others(others, Np)

        velocity_model(self._packed, nu, self._zero5, s.Ts, self._form, self._A, self._D)
        self._B[:5] = self._A[:5, 5:]
        vel_gamma = np.empty((Np + 1, 5, n_z))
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
        nominal = np.empty((Np, 5))
        nominal[0] = eta
        if s.jacobian == "plan" and self._plan_from_qp and self._prev_y_plan is not None:
            nominal[1:] = self._prev_y_plan[1:]
        else:
            nominal[1:] = eta
        gamma_eta = np.empty((Np, 5, n_z))
        chain_over_velocity_kernel(
            nominal, s.Ts, self._vel_phi, vel_gamma, self._phi_eta, gamma_eta
        )
        x0 = np.concatenate([eta, nu, tau_prev])
        free = np.empty((Np, 5))
        free_response_error(
            self._phi_eta, self._no_offset, x0, target, weight, 0, free, self._error,
            self._row_weight,
        )  # fmt: skip
        gamma2 = gamma_eta.reshape(Np * 5, n_z)
        H = np.empty((n_z, n_z))
        f = np.empty(n_z)
        if not weighted_gram(gamma2, self._row_weight, self._error, self._R, self._work, H, f):
            raise ValueError("eta, nu, tau_prev, y_f, neighbours: expected finite values")
        bl, bu = self._bounds.row_bounds(tau_prev)

        # Soft velocity bounds (24) on nu(k+i+1|k) at the constraint samples.
        nu_gamma = vel_gamma[1:]
        nu_free = np.einsum("lrc,c->lr", self._vel_phi[1:], x0[5:])
        g_v = nu_gamma[self._velocity_samples].reshape(-1, n_z)
        f_v = nu_free[self._velocity_samples]
        velocity_rows = SoftRows(
            np.vstack([g_v, -g_v]),
            np.concatenate([(self._u_min - f_v).ravel(), (f_v - self._u_max).ravel()]),
            s.velocity_penalty,
            s.velocity_slack_weight,
        )
        collision = self._no_rows
        if s.collision.enabled and others_arr.shape[0]:
            if self._prev_y_plan is not None:
                own = np.empty((Np, 3))
                own[:-1] = self._prev_y_plan[1:, :3]
                own[-1] = self._prev_y_plan[-1, :3]
            else:
                own = free[:, :3]
            A_ca, lower = collision_rows(own, others_arr, free, gamma_eta, s.collision)
            collision = SoftRows(A_ca, lower, s.collision.penalty, s.collision.slack_weight)
        problem, slack_index = soft_problem(
            H,
            f,
            self._bounds.z_lower,
            self._bounds.z_upper,
            self._bounds.A,
            bl,
            bu,
            (collision, velocity_rows),
        )
        self._last_problem = problem
        warm = None
        if self._prev_z is not None:
            warm = np.zeros(problem.n_variables)
            warm[:n_z] = self._shift @ self._prev_z
        solution = solve_safely(self._solver, problem, warm)
        x = solution.x
        if solution.success and x is not None and x.shape == (problem.n_variables,):
            z = x[:n_z]
            ca_slack = max(float(x[slack_index[0]]), 0.0) if slack_index[0] >= 0 else 0.0
            v_slack = max(float(x[slack_index[1]]), 0.0) if slack_index[1] >= 0 else 0.0
            tau_plan = tau_prev + (self._basis.cumulative @ z).reshape(Np, 5)
            tau_plan[0] = self._clip(tau_plan[0], tau_prev)
            y_plan = free + (gamma2 @ z).reshape(Np, 5)
            nu_plan = nu_free + (nu_gamma.reshape(Np * 5, n_z) @ z).reshape(Np, 5)
            self._prev_z = z.copy()
            self._plan_from_qp = True
            fallback = False
        else:
            tau_plan, y_plan, nu_plan = self._fallback_plan(eta, nu, tau_prev, nominal)
            ca_slack = v_slack = 0.0
            self._prev_z = None
            self._plan_from_qp = False
            self._fallbacks += 1
            fallback = True
        self._prev_tau_plan = tau_plan
        self._prev_y_plan = y_plan
        stats = SolveStats(
            solution.status,
            solution.iterations,
            solution.solve_time,
            solution.active_set_size,
            ca_slack,
            fallback,
        )
        return SingleResult(
            tau_plan[0].copy(), y_plan, tau_plan, stats, nu_plan, v_slack, collision.A.shape[0]
        )

    def _clip(self, value: FloatArray, tau_prev: FloatArray) -> FloatArray:
        return clip_move(value, tau_prev, self._du_min, self._du_max, self._tau_min, self._tau_max)

    def _fallback_plan(
        self, eta: FloatArray, nu: FloatArray, tau_prev: FloatArray, nominal: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Shifted previous force plan, else tau(k-1) held; clipped; outputs simulated."""
        s = self.settings
        Np = s.Np
        if self._prev_tau_plan is not None:
            tau_plan = np.empty((Np, 5))
            tau_plan[:-1] = self._prev_tau_plan[1:]
            tau_plan[-1] = self._prev_tau_plan[-1]
        else:
            tau_plan = np.tile(tau_prev, (Np, 1))
        tau_plan[0] = self._clip(tau_plan[0], tau_prev)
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
