"""Inner-loop (dynamic) distributed MPC of one vehicle, eqs. (34)-(42) and (50)-(53).

Model (34)-(35) with state ``x = [nu(k); tau(k-1)]`` and the force increments as inputs:

    A = [[I - M^-1 Ts (C* + D*), M^-1 Ts], [0, I]],  B = [M^-1 Ts; I],
    D_iv = [M^-1 Ts tau_d_hat; 0],

C* (in the parameters' ``coriolis_form``, default the omega form of PAPER_NOTES
"Vehicle") and D* evaluated at the current nu and frozen over the horizon, tau_d_hat
frozen (PAPER_NOTES "Inner loop"). The cost (41) weighs ``nu(k+l|k) - v_ref(k+l)`` with
Q and the increments with R (on K for the Laguerre form, eq. (52)); the bounds (38)-(39)
hold at every sample (or at ``constraint_samples``); the optional terminal constraint of
Section 3.5 is soft and acts on the terminal velocity error (PAPER_NOTES "Terminal
constraint"). The applied tau(k) always satisfies (38)-(39) (clipped; fallback to the
shifted previous plan or to the held previous force, clipped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvdmpc.mpc.outer_loop import (
    checked_shape,
    clip_move,
    increment_weight,
    make_basis,
    solve_safely,
    warm_start_shift,
)
from auvdmpc.mpc.prediction import (
    IncrementBasis,
    free_response_error,
    increment_constraints,
    lti_kernel,
)
from auvdmpc.mpc.qp import QpProblem, QPSolver, SoftRows, SolveStats, soft_problem, weighted_gram
from auvdmpc.mpc.settings import InnerLoopSettings
from auvdmpc.vehicle.model import FORM_M2C, FORM_OMEGA, coriolis_matrix, damping_matrix
from auvdmpc.vehicle.parameters import VehicleParameters

FloatArray = NDArray[np.float64]


@njit(cache=True)
def velocity_model(
    p: FloatArray,
    nu: FloatArray,
    tau_d_hat: FloatArray,
    Ts: float,
    form: int,
    A: FloatArray,
    D: FloatArray,
) -> None:
    """Fill the frozen matrices of (35) at the current ``nu``.

    ``A`` (10, 10) gets ``[[I - M^-1 Ts (C*(nu) + D*(nu)), M^-1 Ts], [0, I]]`` and ``D``
    (10,) gets ``[M^-1 Ts tau_d_hat; 0]``; ``p`` is ``VehicleParameters.packed()``.
    """
    C = coriolis_matrix(p, nu, form)
    Dm = damping_matrix(p, nu)
    A[:, :] = 0.0
    D[:] = 0.0
    for r in range(5):
        scale = Ts / p[1 + r]
        for c in range(5):
            A[r, c] = (1.0 if r == c else 0.0) - scale * (C[r, c] + Dm[r, c])
        A[r, 5 + r] = scale
        A[5 + r, 5 + r] = 1.0
        D[r] = scale * tau_d_hat[r]


@dataclass(frozen=True, slots=True, eq=False)
class InnerResult:
    """Result of one inner-loop solve."""

    tau: FloatArray
    """Applied force tau(k) = tau(k-1) + du(k), shape (5,); satisfies (38)-(39)."""
    tau_plan: FloatArray
    """Planned forces tau(k+l|k), l = 0..Np-1, shape (Np, 5) (row 0 is tau)."""
    nu_plan: FloatArray
    """Predicted velocities nu(k+l|k), l = 1..Np, shape (Np, 5)."""
    stats: SolveStats
    """Solver statistics; ``slack`` is the terminal slack (0 unless the terminal
    constraint is enabled and had to be relaxed)."""


class InnerLoop:
    """Inner-loop DMPC of one vehicle (eqs. 34-42, 50-53); see the module docstring.

    Parameters
    ----------
    settings : InnerLoopSettings
    params : VehicleParameters
        The nominal model M*, C*, D* the controller knows (Section 4: not the plant's).
    solver : QPSolver
        QP backend, one per controller.
    """

    def __init__(
        self, settings: InnerLoopSettings, params: VehicleParameters, solver: QPSolver
    ) -> None:
        if not isinstance(settings, InnerLoopSettings):
            raise ValueError(f"settings: expected InnerLoopSettings, got {type(settings).__name__}")
        if not isinstance(params, VehicleParameters):
            raise ValueError(f"params: expected VehicleParameters, got {type(params).__name__}")
        if not callable(getattr(solver, "solve", None)):
            raise ValueError(f"solver: expected an object with a solve method, got {solver!r}")
        self.settings = settings
        self.params = params
        self._solver = solver
        s = settings
        Np = s.Np
        self._packed = params.packed()
        self._form = FORM_OMEGA if params.coriolis_form == "omega" else FORM_M2C
        self._basis = make_basis(Np, s.Nc, s.laguerre)
        self._bounds = increment_constraints(
            self._basis, s.constraint_samples, s.du_min, s.du_max, s.tau_min, s.tau_max
        )
        self._R = increment_weight(self._basis, s.R, s.laguerre)
        self._shift = warm_start_shift(self._basis, s.laguerre)
        self._Q = np.array(s.Q)
        self._du_min = np.array(s.du_min)
        self._du_max = np.array(s.du_max)
        self._tau_min = np.array(s.tau_min)
        self._tau_max = np.array(s.tau_max)
        n_z = self._basis.n_parameters
        self._B = np.zeros((10, 5))
        self._B[5:] = np.eye(5)
        self._C = np.hstack([np.eye(5), np.zeros((5, 5))])
        self._A = np.empty((10, 10))
        self._D = np.empty(10)
        self._phi = np.empty((Np + 1, 5, 10))
        self._offset = np.empty((Np + 1, 5))
        self._work = np.empty((Np * 5, n_z))
        self._error = np.empty(Np * 5)
        self._row_weight = np.empty(Np * 5)
        self._no_rows = SoftRows(np.zeros((0, n_z)), np.zeros(0), 0.0, 1.0)
        self.reset()

    @property
    def n_parameters(self) -> int:
        """Decision variables of the QP without slack: 5 Nc, or sum M_p (Laguerre)."""
        return self._basis.n_parameters

    @property
    def basis(self) -> IncrementBasis:
        """The increment basis (standard or Laguerre)."""
        return self._basis

    @property
    def fallbacks(self) -> int:
        """Number of solves since construction/reset that used a fallback."""
        return self._fallbacks

    @property
    def last_problem(self) -> QpProblem | None:
        """The QP of the last solve, for inspection and reference solvers."""
        return self._last_problem

    def reset(self) -> None:
        """Forget the previous plan and warm start."""
        self._prev_tau_plan: FloatArray | None = None
        self._prev_z: FloatArray | None = None
        self._fallbacks = 0
        self._last_problem: QpProblem | None = None

    def solve(
        self, nu: ArrayLike, tau_prev: ArrayLike, tau_d_hat: ArrayLike, v_ref: ArrayLike
    ) -> InnerResult:
        """Solve the inner QP (42) or (53) at time k.

        Parameters
        ----------
        nu : array_like, shape (5,)
            Current body velocity nu(k).
        tau_prev : array_like, shape (5,)
            Previous force tau(k-1); (39) holds for it in normal use.
        tau_d_hat : array_like, shape (5,)
            Compound-disturbance estimate, frozen over the horizon.
        v_ref : array_like, shape (Np, 5)
            Row l-1 is the target of nu(k+l|k) (the caller supplies the outer plan shifted
            as PAPER_NOTES "Outer loop" says).

        Returns
        -------
        InnerResult

        Raises
        ------
        ValueError
            For arguments of the wrong shape or with non-finite values.
        """
        s = self.settings
        Np = s.Np
        n_z = self._basis.n_parameters
        nu = checked_shape("nu", nu, (5,))
        tau_prev = checked_shape("tau_prev", tau_prev, (5,))
        tau_d_hat = checked_shape("tau_d_hat", tau_d_hat, (5,))
        v_ref = checked_shape("v_ref", v_ref, (Np, 5))

        velocity_model(self._packed, nu, tau_d_hat, s.Ts, self._form, self._A, self._D)
        self._B[:5] = self._A[:5, 5:]
        gamma = np.empty((Np + 1, 5, n_z))
        lti_kernel(
            self._A,
            self._B,
            self._C,
            self._D,
            self._basis.input_of_column,
            self._basis.values,
            self._phi,
            gamma,
            self._offset,
        )
        gamma2 = gamma[1:].reshape(Np * 5, n_z)
        x0 = np.concatenate([nu, tau_prev])
        free = np.empty((Np, 5))
        free_response_error(
            self._phi, self._offset, x0, v_ref, self._Q, 1, free, self._error, self._row_weight
        )
        H = np.empty((n_z, n_z))
        f = np.empty(n_z)
        if not weighted_gram(gamma2, self._row_weight, self._error, self._R, self._work, H, f):
            raise ValueError("nu, tau_prev, tau_d_hat, v_ref: expected finite values")
        bl, bu = self._bounds.row_bounds(tau_prev)

        soft = self._no_rows
        if s.terminal.enabled:
            g_end = gamma[Np]
            gap = v_ref[-1] - free[-1]
            soft = SoftRows(
                np.vstack([g_end, -g_end]),
                np.concatenate([gap, -gap]),
                s.terminal.penalty,
                s.terminal.slack_weight,
            )
        problem, slack_index = soft_problem(
            H, f, self._bounds.z_lower, self._bounds.z_upper, self._bounds.A, bl, bu, (soft,)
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
            slack = max(float(x[slack_index[0]]), 0.0) if slack_index[0] >= 0 else 0.0
            tau_plan = tau_prev + (self._basis.cumulative @ z).reshape(Np, 5)
            tau_plan[0] = self._clip(tau_plan[0], tau_prev)
            nu_plan = free + (gamma2 @ z).reshape(Np, 5)
            self._prev_z = z.copy()
            fallback = False
        else:
            tau_plan, nu_plan = self._fallback_plan(x0, tau_prev)
            slack = 0.0
            self._prev_z = None
            self._fallbacks += 1
            fallback = True
        self._prev_tau_plan = tau_plan
        stats = SolveStats(
            solution.status,
            solution.iterations,
            solution.solve_time,
            solution.active_set_size,
            slack,
            fallback,
        )
        return InnerResult(tau_plan[0].copy(), tau_plan, nu_plan, stats)

    def _clip(self, value: FloatArray, tau_prev: FloatArray) -> FloatArray:
        return clip_move(value, tau_prev, self._du_min, self._du_max, self._tau_min, self._tau_max)

    def _fallback_plan(self, x0: FloatArray, tau_prev: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Shifted previous plan (tau(k) = previous tau_plan[1]), else tau(k-1) held.

        The velocities follow the fallback forces through this period's model (35).
        """
        Np = self.settings.Np
        if self._prev_tau_plan is not None:
            tau_plan = np.empty((Np, 5))
            tau_plan[:-1] = self._prev_tau_plan[1:]
            tau_plan[-1] = self._prev_tau_plan[-1]
        else:
            tau_plan = np.tile(tau_prev, (Np, 1))
        tau_plan[0] = self._clip(tau_plan[0], tau_prev)
        nu_plan = np.empty((Np, 5))
        state = np.zeros(10)
        state[:5] = x0[:5]
        # Rare path (solver failure): a plain simulation of (35) with tau given directly.
        for l in range(Np):
            state[5:] = tau_plan[l]
            state = self._A @ state + self._D
            nu_plan[l] = state[:5]
        return tau_plan, nu_plan
