"""Inner-loop (dynamic) distributed MPC of one vehicle, eqs. (34)-(42) and (50)-(53).

Model (34)-(35) with state ``x = [nu(k); tau(k-1)]`` and the force increments as inputs:

    A = [[I - M^-1 Ts (C* + D*), M^-1 Ts], [0, I]],  B = [M^-1 Ts; I],
    D_iv = [M^-1 Ts tau_d_hat; 0],

C* (in the parameters' ``coriolis_form``, default the omega form of docs/decisions.md
"Vehicle") and D* evaluated at the current nu and frozen over the horizon, tau_d_hat
frozen (docs/decisions.md "Inner loop"). The cost (41) weighs ``nu(k+l|k) - v_ref(k+l)`` with
Q and the increments with R (on K for the Laguerre form, eq. (52)); the bounds (38)-(39)
hold at every sample (or at ``constraint_samples``); the optional terminal constraint of
Section 3.5 is soft and acts on the terminal velocity error (docs/decisions.md "Terminal
constraint"). The applied tau(k) always satisfies (38)-(39) (clipped; fallback to the
shifted previous plan or to the held previous force, clipped).

Solve path as in :mod:`auvdmpc.mpc.outer_loop`: one compiled kernel for the model, the
prediction (:func:`velocity_prediction_kernel`, which uses the block structure of (35))
and, with a DAQP backend and C* in the omega form without Munk moments (and no terminal
rows), the exact translation/rotation blocks of the QP (:mod:`auvdmpc.mpc.blocks`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvdmpc.mpc.blocks import fill_blocks
from auvdmpc.mpc.core import (
    BLOCKS_FILLED,
    NOT_FINITE,
    WHOLE_QP,
    LoopCore,
    PlanArguments,
    check_loop_arguments,
    fill_arguments,
    load_into,
    plans_from_decision,
    prediction_finite,
)
from auvdmpc.mpc.prediction import free_response_error
from auvdmpc.mpc.qp import QpProblem, QPSolver, SolveStats, weighted_gram
from auvdmpc.mpc.settings import InnerLoopSettings
from auvdmpc.mpc.soft import SoftRows, soft_problem
from auvdmpc.vehicle.model import (
    FORM_OMEGA,
    coriolis_form_code,
    coriolis_matrix,
    damping_matrix,
)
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


@njit(cache=True)
def velocity_prediction_kernel(
    A: FloatArray,
    D: FloatArray,
    columns: NDArray[np.int64],
    values: FloatArray,
    phi: FloatArray,
    gamma: FloatArray,
    offset: FloatArray,
) -> None:
    """:func:`~auvdmpc.mpc.prediction.lti_kernel` for the structure of (35), C = [I, 0].

    With ``A = [[Ad, Bd], [0, I]]``, ``B = [Bd; I]`` and ``D = [dd; 0]`` the blocks are
    ``C A^m = [Ad^m, S_m]`` with ``S_m = sum_{j<m} Ad^j Bd``, the Markov parameters
    ``C A^m B = S_(m+1)`` and ``C A^m D = Ad^m dd``: 5 x 5 products instead of 10 x 10
    ones, and the Toeplitz sum of Gamma skips the (output, input) pairs whose Markov
    parameters are all zero (across the translation/rotation blocks). Same outputs
    (shapes (Np+1, 5, 10), (Np+1, 5, n_z), (Np+1, 5)) as ``lti_kernel``.
    """
    Np = values.shape[0]
    n_z = columns.shape[0]
    power = np.eye(5)  # Ad^m
    following = np.empty((5, 5))
    total_b = np.zeros((5, 5))  # S_m
    markov = np.empty((Np, 5, 5))
    phi[0, :, :] = 0.0
    for r in range(5):
        phi[0, r, r] = 1.0
        offset[0, r] = 0.0
    for m in range(Np):
        for r in range(5):
            acc = offset[m, r]
            for k in range(5):
                acc += power[r, k] * D[k]
            offset[m + 1, r] = acc
            for c in range(5):
                acc_b = 0.0
                acc_a = 0.0
                for k in range(5):
                    acc_b += power[r, k] * A[k, 5 + c]
                    acc_a += power[r, k] * A[k, c]
                total_b[r, c] += acc_b
                following[r, c] = acc_a
        for r in range(5):
            for c in range(5):
                power[r, c] = following[r, c]
                markov[m, r, c] = total_b[r, c]
                phi[m + 1, r, c] = power[r, c]
                phi[m + 1, r, 5 + c] = total_b[r, c]
    gamma[0, :, :] = 0.0
    for c in range(n_z):
        p = columns[c]
        for r in range(5):
            coupled = False
            for m in range(Np):
                if markov[m, r, p] != 0.0:
                    coupled = True
                    break
            for l in range(1, Np + 1):
                total = 0.0
                if coupled:
                    for j in range(l):
                        total += markov[l - 1 - j, r, p] * values[j, c]
                gamma[l, r, c] = total


@njit(cache=True)
def _inner_prediction(
    nu: FloatArray,
    tau_prev: FloatArray,
    tau_d_hat: FloatArray,
    v_ref: FloatArray,
    p: FloatArray,
    form: int,
    Ts: float,
    Q: FloatArray,
    columns: NDArray[np.int64],
    values: FloatArray,
    A: FloatArray,
    D: FloatArray,
    phi: FloatArray,
    gamma: FloatArray,
    offset: FloatArray,
    free: FloatArray,
    error: FloatArray,
    row_weight: FloatArray,
    fill: int,
    block_index: NDArray[np.int64],
    row_data: FloatArray,
    R_flat: FloatArray,
    H_flat: FloatArray,
    f_flat: FloatArray,
    lower_flat: FloatArray,
    upper_flat: FloatArray,
) -> int:
    """Model (35), prediction (37), cost terms of (41) and, with ``fill``, the QP blocks.

    ``phi`` ((Np + 1) * 5, 10) and ``gamma`` ((Np + 1) * 5, n_z) are stacked by sample
    (sample 0 is the current one). Returns the :class:`~auvdmpc.mpc.core.KernelOutcome` as
    :func:`auvdmpc.mpc.outer_loop._outer_prediction` does.
    """
    Np = v_ref.shape[0]
    n_z = columns.shape[0]
    velocity_model(p, nu, tau_d_hat, Ts, form, A, D)
    phi3 = phi.reshape(Np + 1, 5, 10)
    velocity_prediction_kernel(A, D, columns, values, phi3, gamma.reshape(Np + 1, 5, n_z), offset)
    x0 = np.empty(10)
    for r in range(5):
        x0[r] = nu[r]
        x0[5 + r] = tau_prev[r]
    free_response_error(phi3, offset, x0, v_ref, Q, 1, free, error, row_weight)
    predicted = gamma[5:]
    if not prediction_finite(error, predicted):
        return NOT_FINITE
    if fill and fill_blocks(
        predicted, row_weight, error, tau_prev, block_index, row_data, R_flat, H_flat, f_flat,
        lower_flat, upper_flat,
    ):  # fmt: skip
        return BLOCKS_FILLED
    return WHOLE_QP


@dataclass(slots=True, eq=False)
class InnerResult:
    """Result of one inner-loop solve (a plain record, as :class:`SolveStats`)."""

    tau: FloatArray
    """Applied force tau(k) = tau(k-1) + du(k), shape (5,); satisfies (38)-(39)."""
    tau_plan: FloatArray
    """Planned forces tau(k+l|k), l = 0..Np-1, shape (Np, 5) (row 0 is tau)."""
    nu_plan: FloatArray
    """Predicted velocities nu(k+l|k), l = 1..Np, shape (Np, 5)."""
    stats: SolveStats
    """Solver statistics; ``slack`` is the terminal slack (0 unless the terminal
    constraint is enabled and had to be relaxed)."""


class InnerPredictionData(NamedTuple):
    """The fixed trailing arguments of :func:`_inner_prediction` (named as its parameters,
    checked by a test): the model, the settings and the work arrays, bound once."""

    p: FloatArray
    form: int
    Ts: float
    Q: FloatArray
    columns: NDArray[np.int64]
    values: FloatArray
    A: FloatArray
    D: FloatArray
    phi: FloatArray
    gamma: FloatArray
    offset: FloatArray
    free: FloatArray
    error: FloatArray
    row_weight: FloatArray
    fill: int
    block_index: NDArray[np.int64]
    row_data: FloatArray
    R_flat: FloatArray
    H_flat: FloatArray
    f_flat: FloatArray
    lower_flat: FloatArray
    upper_flat: FloatArray


class InnerLoop(LoopCore):
    """Inner-loop DMPC of one vehicle (eqs. 34-42, 50-53); see the module docstring.

    Parameters
    ----------
    settings : InnerLoopSettings
    params : VehicleParameters
        The nominal model M*, C*, D* the controller knows (Section 4: not the plant's).
    solver : QPSolver
        QP backend, one per controller.
    """

    settings: InnerLoopSettings

    def __init__(
        self, settings: InnerLoopSettings, params: VehicleParameters, solver: QPSolver
    ) -> None:
        check_loop_arguments(settings, InnerLoopSettings, solver, params)
        s = settings
        self.params = params
        self._packed = params.packed()
        self._form = coriolis_form_code(params)
        # Exact split (auvdmpc.mpc.blocks): C* in the omega form without Munk moments
        # couples u, v, w among themselves only; the terminal rows share one slack.
        separable = self._form == FORM_OMEGA and not params.munk_moment and not s.terminal.enabled
        self._set_up_core(s, solver, (s.tau_min, s.tau_max), split=separable)
        Np = s.Np
        self._Q = np.array(s.Q)
        n_z = self._basis.n_parameters
        self._nu = np.empty(5)
        self._tau_prev = np.empty(5)
        self._tau_d_hat = np.empty(5)
        self._v_ref = np.empty((Np, 5))
        self._A = np.empty((10, 10))
        self._D = np.empty(10)
        self._phi2 = np.empty(((Np + 1) * 5, 10))
        self._gamma2 = np.empty(((Np + 1) * 5, n_z))
        self._gamma = self._gamma2.reshape(Np + 1, 5, n_z)
        # rows of nu(k+1|k) .. nu(k+Np|k) (the outputs of (37))
        self._gamma_nu = self._gamma2[5:]
        self._free = np.empty((Np, 5))
        self._offset = np.empty((Np + 1, 5))
        self._work = np.empty((Np * 5, n_z))
        self._error = np.empty(Np * 5)
        self._row_weight = np.empty(Np * 5)
        # The kernels' arguments that never change, bound once (they are called per period).
        self._prediction_data = InnerPredictionData(
            self._packed, self._form, s.Ts, self._Q, self._basis.input_of_column,
            self._basis.values, self._A, self._D, self._phi2, self._gamma2, self._offset,
            self._free, self._error, self._row_weight, *fill_arguments(self._layout),
        )  # fmt: skip
        self._plan_args = PlanArguments(
            self._basis.cumulative, self._free, self._gamma_nu, self._du_min, self._du_max,
            self._lower, self._upper,
        )  # fmt: skip
        self.reset()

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
            as docs/decisions.md "Outer loop" says).

        Returns
        -------
        InnerResult

        Raises
        ------
        ValueError
            For arguments of the wrong shape or with non-finite values.
        """
        Np = self.settings.Np
        nu = load_into(self._nu, "nu", nu)
        tau_prev = load_into(self._tau_prev, "tau_prev", tau_prev)
        tau_d_hat = load_into(self._tau_d_hat, "tau_d_hat", tau_d_hat)
        v_ref = load_into(self._v_ref, "v_ref", v_ref)
        outcome = _inner_prediction(nu, tau_prev, tau_d_hat, v_ref, *self._prediction_data)
        if outcome == NOT_FINITE:
            raise ValueError("nu, tau_prev, tau_d_hat, v_ref: expected finite values")
        self._last_problem = None
        self._last_inputs = (tau_prev, v_ref)
        if outcome == BLOCKS_FILLED:
            result = self._solve_blocks()
        else:
            result = self._solve_whole(tau_prev, v_ref)
        if result.ok:
            tau_plan = np.empty((Np, 5))
            nu_plan = np.empty((Np, 5))
            plans_from_decision(result.z, tau_prev, tau_plan, nu_plan, *self._plan_args)
        else:
            tau_plan, nu_plan = self._fallback_plan(nu, tau_prev)
        stats = self._conclude(result, tau_plan)
        return InnerResult(tau_plan[0].copy(), tau_plan, nu_plan, stats)

    def _full_problem(
        self, tau_prev: FloatArray, v_ref: FloatArray
    ) -> tuple[QpProblem, tuple[int, ...]]:
        """The whole QP (42)/(53) of the current buffers, with the terminal rows if enabled."""
        s = self.settings
        n_z = self._basis.n_parameters
        H = np.empty((n_z, n_z))
        f = np.empty(n_z)
        weighted_gram(self._gamma_nu, self._row_weight, self._error, self._R, self._work, H, f)
        bl, bu = self._bounds.row_bounds(tau_prev)
        soft = self._no_rows
        if s.terminal.enabled:
            g_end = self._gamma[s.Np]
            gap = v_ref[-1] - self._free[-1]
            soft = SoftRows(
                np.vstack([g_end, -g_end]),
                np.concatenate([gap, -gap]),
                s.terminal.penalty,
                s.terminal.slack_weight,
            )
        return soft_problem(
            H, f, self._bounds.z_lower, self._bounds.z_upper, self._bounds.A, bl, bu, (soft,)
        )

    def _fallback_plan(self, nu: FloatArray, tau_prev: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Shifted previous plan (tau(k) = previous tau_plan[1]), else tau(k-1) held.

        The velocities follow the fallback forces through this period's model (35).
        """
        tau_plan = self._held_plan(tau_prev)
        nu_plan = np.empty((self.settings.Np, 5))
        state = np.zeros(10)
        state[:5] = nu
        # Rare path (solver failure): a plain simulation of (35) with tau given directly.
        for l in range(nu_plan.shape[0]):
            state[5:] = tau_plan[l]
            state = self._A @ state + self._D
            nu_plan[l] = state[:5]
        return tau_plan, nu_plan
