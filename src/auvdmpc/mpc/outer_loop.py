"""Outer-loop (kinematic) distributed MPC of one vehicle, eqs. (18)-(33).

State ``x = [eta(k); v(k-1)]``, inputs the velocity increments ``du(k+j)``; the
prediction (19)-(23) evaluates J along the vehicle's own previous plan shifted by one
step (docs/decisions.md "Outer loop"; ``jacobian='frozen'`` gives the paper's J(eta(k))). The
cost (30) weighs the tracking error to ``y_if`` with Q_f, the error to every neighbour's
shifted plan plus ``r_ij`` with ``a_ij Q_n`` and the increments with R (on K for the
Laguerre form, eq. (52)). The bounds (24)-(25) hold at every sample of the horizon (or at
``constraint_sample_indices``). Collision avoidance (26)-(28) is linearised around the nominal
sequences and soft (:func:`collision_rows`). The applied ``v(k)`` of (33) always satisfies
(24)-(25): the QP's answer is clipped into the bounds (solver tolerance leaves excursions
of order 1e-12) and, if the solver fails, the shifted previous plan or the held previous
command is used instead, clipped too.

Solve path (BENCHMARKS.md). One compiled kernel forms the prediction, the cost terms, the
collision rows and, with a DAQP backend, the two exact blocks of the QP (translation and
rotation, :mod:`auvdmpc.mpc.blocks`); a block whose unconstrained minimiser satisfies its
bounds is solved by that check, the others by their own persistent DAQP model. Any other
backend (cvxpy, qpsolvers, a wrapper) gets the whole QP (:attr:`OuterLoop.last_problem`,
which is also what the blocks split exactly).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntFlag
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvdmpc.log_codes import BRAKING_ACTIONS
from auvdmpc.mpc.blocks import BlockLayout, fill_blocks
from auvdmpc.mpc.broadcast import BROADCAST_FIRST_LEAD, Broadcast, broadcast_breach, broadcast_rows
from auvdmpc.mpc.core import (
    BLOCKS_FILLED,
    FLOAT64,
    NOT_FINITE,
    WHOLE_QP,
    LoopCore,
    LoopMemory,
    PlanArguments,
    SolveOutcome,
    check_loop_arguments,
    checked_shape,
    fill_arguments,
    load_into,
    plans_from_decision,
    prediction_finite,
    shift_and_hold,
    shifted,
)
from auvdmpc.mpc.prediction import integrator_chain_kernel
from auvdmpc.mpc.qp import (
    DaqpSolver,
    DaqpWorkspace,
    QpProblem,
    QPSolver,
    SolveStats,
    weighted_gram,
)
from auvdmpc.mpc.safety import (
    SafetyAction,
    SafetyLayer,
    commitment_kept,
    commitment_rows,
    robust_rows,
    safety_layer,
)
from auvdmpc.mpc.settings import CollisionSettings, OuterLoopSettings
from auvdmpc.mpc.soft import (
    SoftAssembly,
    SoftRows,
    assemble_soft,
    grouped_rows,
    soft_problem,
    with_worst_slack,
)
from auvdmpc.mpc.terms import Neighbour, TrackingTerms, _collision_kernel, stack_others

FloatArray = NDArray[np.float64]


class PlanUse(IntFlag):
    """How :func:`_outer_prediction` uses the previous plan (its ``plan_use`` argument)."""

    NONE = 0
    """No previous plan: J frozen at eta(k), collision rows around the free response."""
    SHIFTED = 1
    """A previous plan exists: collision rows are linearised around it, shifted."""
    JACOBIAN = 2
    """J_m is evaluated along it (``jacobian='plan'`` and the plan came from a QP)."""


# PlanUse as plain ints, which numba freezes into the kernel.
NO_PLAN = int(PlanUse.NONE)
SHIFTED_PLAN = int(PlanUse.SHIFTED)
JACOBIAN_ALONG_PLAN = int(PlanUse.JACOBIAN)

# The safety actions every solve reads, bound once: an enum member costs an attribute
# lookup through its class (BENCHMARKS.md "Side by side").
_NO_ACTION = SafetyAction.NONE


@njit(cache=True)
def _chain_free_error(
    eta: FloatArray,
    v_prev: FloatArray,
    cum_jac: FloatArray,
    weighted: FloatArray,
    weight: FloatArray,
    free: FloatArray,
    error: FloatArray,
    row_weight: FloatArray,
) -> None:
    """Free response eta + P_l v(k-1), its error to the combined target, row weights."""
    Np = cum_jac.shape[0] - 1
    for l in range(Np):
        for r in range(5):
            val = eta[r]
            for c in range(5):
                val += cum_jac[l + 1, r, c] * v_prev[c]
            free[l, r] = val
            # weight 0: no term of (30) on this output (no leader, no neighbour heard)
            error[l * 5 + r] = val - weighted[l, r] / weight[r] if weight[r] > 0.0 else 0.0
            row_weight[l * 5 + r] = weight[r]


@dataclass(slots=True, eq=False)
class OuterResult:
    """Result of one outer-loop solve (a plain record, as :class:`SolveStats`)."""

    v_cmd: FloatArray
    """Commanded velocity v(k) = v(k-1) + du(k) of eq. (33), shape (5,); satisfies (24)-(25)."""
    v_plan: FloatArray
    """Planned velocities v(k+l|k), l = 0..Np-1, shape (Np, 5) (row 0 is v_cmd)."""
    y_plan: FloatArray
    """Predicted outputs y(k+l|k), l = 1..Np, shape (Np, 5): the message to neighbours."""
    stats: SolveStats
    """Solver statistics (slack = collision slack used, fallback flag)."""
    n_ca_rows: int
    """Number of collision-avoidance rows in this QP."""
    safety: SafetyAction = SafetyAction.NONE
    """What the safety layer did (robust form, docs/safety.md); the plans are the braking
    plan when it is :attr:`~auvdmpc.mpc.safety.SafetyAction.BRAKE`."""
    broadcast_breach: float = math.nan
    """Largest excess [m] of the applied plan over the broadcast commitment's box (0: kept;
    NaN: no commitment this period; docs/safety.md "Broadcast commitment")."""


@njit(cache=True)
def _outer_prediction(
    eta: FloatArray,
    v_prev: FloatArray,
    weighted: FloatArray,
    weight: FloatArray,
    previous: FloatArray,
    plan_use: int,
    others: FloatArray,
    A_ca: FloatArray,
    lower_ca: FloatArray,
    Ts: float,
    collision_on: bool,
    r_d: float,
    threshold: float,
    midpoint: bool,
    columns: NDArray[np.int64],
    values: FloatArray,
    cum_jac: FloatArray,
    gamma: FloatArray,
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
) -> tuple[int, int]:
    """Prediction (19)-(23), cost terms of (30), collision rows and, with ``fill``, the blocks.

    ``previous`` is the previous plan (row m = y(k+m|k-1)); ``plan_use`` (:class:`PlanUse`)
    says whether there is one and whether J_m is evaluated along it (docs/decisions.md
    "Outer loop"; else at eta(k) throughout). ``cum_jac`` ((Np + 1) * 5, 5) and ``gamma``
    (Np * 5, n_z) are stacked by sample. With ``collision_on`` the rows of
    :func:`~auvdmpc.mpc.terms.collision_rows` (``r_d``, ``threshold`` and ``midpoint`` as
    there) against ``others`` (n_o, Np, 3), linearised around the previous plan shifted
    (or the free response before the first plan), go to ``A_ca`` and ``lower_ca``
    (capacity n_o Np). Returns the :class:`~auvdmpc.mpc.core.KernelOutcome`
    (``BLOCKS_FILLED`` when :func:`auvdmpc.mpc.blocks.fill_blocks` wrote the blocks) and
    the number of collision rows.
    """
    Np = free.shape[0]
    n_z = columns.shape[0]
    use_plan = plan_use & JACOBIAN_ALONG_PLAN
    nominal = np.empty((Np, 5))
    for c in range(5):
        nominal[0, c] = eta[c]
    for m in range(1, Np):
        for c in range(5):
            nominal[m, c] = previous[m, c] if use_plan else eta[c]
    jac = cum_jac.reshape(Np + 1, 5, 5)
    gamma3 = gamma.reshape(Np, 5, n_z)
    integrator_chain_kernel(nominal, Ts, columns, values, jac, gamma3)
    _chain_free_error(eta, v_prev, jac, weighted, weight, free, error, row_weight)
    if not prediction_finite(error, gamma):
        return NOT_FINITE, 0
    n_ca = 0
    if collision_on and others.shape[0] > 0:
        own = np.empty((Np, 3))
        if plan_use & SHIFTED_PLAN:
            shift_and_hold(own, previous, 1)
        else:
            own[:, :] = free[:, :3]
        n_ca = _collision_kernel(
            own, others, free, gamma3, r_d, threshold, midpoint, A_ca, lower_ca
        )
    if fill and fill_blocks(
        gamma, row_weight, error, v_prev, block_index, row_data, R_flat, H_flat, f_flat, lower_flat,
        upper_flat,
    ):  # fmt: skip
        return BLOCKS_FILLED, n_ca
    return WHOLE_QP, n_ca


class SoftBlock:
    """The translation block with the collision rows and their slacks (26)-(28).

    Same construction as :func:`auvdmpc.mpc.soft.soft_problem` on the block
    (:func:`~auvdmpc.mpc.soft.assemble_soft`): the slacks are the last variables, the soft
    rows follow the bound rows. A new DAQP model is set up only when the number of
    collision rows or slacks changes.
    """

    def __init__(self, layout: BlockLayout, solver: DaqpSolver, col: CollisionSettings) -> None:
        self._solver = solver
        self._cols = layout.cols[0]
        H_t, f_t, A_t, upper_t, lower_t = layout.views(0)
        n = f_t.shape[0]
        self._n = n
        self._block = (H_t, f_t, lower_t[:n], upper_t[:n], A_t, lower_t[n:], upper_t[n:])
        self._col = col
        self._one_slack = np.zeros(0, dtype=np.int64)
        self.n_slacks = 1
        self.reset()

    def reset(self) -> None:
        """Drop the DAQP model (the next :meth:`fill` sets one up)."""
        self._ws: DaqpWorkspace | None = None
        self._out: tuple[FloatArray, ...] = ()

    def fill(
        self,
        A_ca: FloatArray,
        lower: FloatArray,
        hard: tuple[FloatArray, FloatArray, FloatArray] | None = None,
        slack_of_row: NDArray[np.int64] | None = None,
    ) -> DaqpWorkspace:
        """Write the block with the rows ``A_ca z + s >= lower`` into the DAQP model.

        ``hard`` = (C, lo, hi): extra hard rows ``lo <= C z <= hi`` of the whole decision
        (the commitment of docs/safety.md, positions only: translation columns), after the
        bound rows. ``slack_of_row`` (r,): the slack of every row (0, 1, ...; the robust
        rows' one per neighbour); None: one slack for all (eqs. (26)-(28)).
        """
        H_t, f_t, lb_t, ub_t, A_t, bl_t, bu_t = self._block
        if hard is not None:
            C, lo, hi = hard
            A_t = np.vstack([A_t, C[:, self._cols]])
            bl_t = np.concatenate([bl_t, lo])
            bu_t = np.concatenate([bu_t, hi])
        n, m, r = self._n, A_t.shape[0], A_ca.shape[0]
        if slack_of_row is None:
            # per fill, not per model: hard rows can trade places with soft ones at an
            # equal total, and the kernel does not check bounds (it wrote past this once)
            if self._one_slack.shape[0] < r:
                self._one_slack = np.zeros(r, dtype=np.int64)
            slack_of_row = self._one_slack[:r]
        k = int(slack_of_row[r - 1]) + 1 if r else 1
        self.n_slacks = k
        ws = self._ws
        if ws is None or ws.shape != (n + k, m + r):
            ws = self._ws = self._solver.workspace(
                np.zeros((n + k, n + k)), np.zeros(n + k), np.zeros((m + r, n + k)),
                np.zeros(n + k + m + r), np.zeros(n + k + m + r),
            )  # fmt: skip
            self._out = (
                ws.H, ws.f, ws.blower[: n + k], ws.bupper[: n + k], ws.A,
                ws.blower[n + k :], ws.bupper[n + k :],
                np.full(k, self._col.penalty), np.full(k, self._col.slack_weight),
            )  # fmt: skip
        H, f, lb, ub, A, bl, bu, penalty, weight = self._out
        assemble_soft(
            *SoftAssembly(
                H_t, f_t, lb_t, ub_t, A_t, bl_t, bu_t, A_ca, self._cols, lower, slack_of_row,
                penalty, weight, H, f, lb, ub, A, bl, bu,
            )
        )  # fmt: skip
        return ws


class PeriodQp(NamedTuple):
    """What every QP solve of one period shares: whether the kernel filled the blocks, the
    pose and previous command it was predicted from, and its collision rows."""

    blocks: bool
    eta: FloatArray
    v_prev: FloatArray
    A_ca: FloatArray
    lower: FloatArray
    slack_of_row: NDArray[np.int64] | None


class OuterPredictionData(NamedTuple):
    """The fixed trailing arguments of :func:`_outer_prediction` (named as its parameters,
    checked by a test): the loop's settings and work arrays, bound once."""

    Ts: float
    collision_on: bool
    r_d: float
    threshold: float
    midpoint: bool
    columns: NDArray[np.int64]
    values: FloatArray
    cum_jac: FloatArray
    gamma: FloatArray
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


class OuterLoop(LoopCore):
    """Outer-loop DMPC of one vehicle (eqs. 18-33); see the module docstring.

    Parameters
    ----------
    settings : OuterLoopSettings
    solver : QPSolver
        QP backend (:func:`auvdmpc.mpc.qp.make_solver`); one per controller, because a
        persistent backend keeps the warm start of this controller's problem. With a
        :class:`~auvdmpc.mpc.qp.DaqpSolver` the QP is split exactly into its translation
        and rotation blocks (:mod:`auvdmpc.mpc.blocks`), each a persistent DAQP model with
        the solver's settings; any other backend gets the whole QP.
    """

    settings: OuterLoopSettings

    def __init__(self, settings: OuterLoopSettings, solver: QPSolver) -> None:
        check_loop_arguments(settings, OuterLoopSettings, solver)
        s = settings
        # J of eq. (3): (u, v, w) drive (x, y, z) only, (q, r) drive (theta, psi) only.
        self._set_up_core(s, solver, (s.u_min, s.u_max), split=True)
        Np = s.Np
        self._terms = TrackingTerms(Np, np.array(s.Q_f), np.array(s.Q_n))
        n_z = self._basis.n_parameters
        # Work arrays of the compiled kernels, reused every period.
        self._eta = np.empty(5)
        self._v_prev = np.empty(5)
        self._cum_jac2 = np.empty(((Np + 1) * 5, 5))
        self._cum_jac = self._cum_jac2.reshape(Np + 1, 5, 5)
        self._gamma2 = np.empty((Np * 5, n_z))
        self._free = np.empty((Np, 5))
        self._work = np.empty((Np * 5, n_z))
        self._row_weight = np.empty(Np * 5)
        self._error = np.empty(Np * 5)
        col = s.collision
        midpoint = col.form == "midpoint"
        threshold = 0.5 * col.r_s + col.margin if midpoint else col.r_s
        self._ca_threshold = threshold
        self._position_margin = 0.0
        # robust form (docs/safety.md): the rows come from the safety layer, not the kernel
        self.safety: SafetyLayer | None = None
        if col.robust:
            self.safety = safety_layer(s.Ts, s.du_min, s.du_max, s.u_min, s.u_max, Np, col)
        self._commitment = 0.0 if self.safety is None else self.safety.model.commitment_slope
        # how far back into a broadcast box a plan is asked to move per lead after lead 2:
        # the smallest velocity increment of (u, v, w) (eq. (25)) over one period
        du = np.minimum(np.abs(np.array(s.du_min[:3])), np.abs(np.array(s.du_max[:3])))
        self._recovery = float(du.min()) * s.Ts
        self._recovery_steps = np.maximum(np.arange(1, Np + 1) - BROADCAST_FIRST_LEAD, 0)
        # Collision rows of the last solve (capacity grows with the number of others).
        self._ca_A = np.empty((0, n_z))
        self._ca_lower = np.empty(0)
        self._ca_slack = np.empty(0, dtype=np.int64)
        # What solve() reads every period, bound once.
        self._Np = Np
        self._jacobian_along_plan = s.jacobian == "plan"
        self._collision_on = col.enabled
        nominal_rows = col.enabled and not col.robust
        self._prediction_data = OuterPredictionData(
            s.Ts, nominal_rows, col.r_d, threshold, midpoint, self._basis.input_of_column,
            self._basis.values, self._cum_jac2, self._gamma2, self._free, self._error,
            self._row_weight, *fill_arguments(self._layout),
        )  # fmt: skip
        self._plan_args = PlanArguments(
            self._basis.cumulative, self._free, self._gamma2, self._du_min, self._du_max,
            self._lower, self._upper,
        )  # fmt: skip
        self._soft: SoftBlock | None = None
        if self._layout is not None:
            assert isinstance(solver, DaqpSolver)
            self._soft = SoftBlock(self._layout, solver, col)
        self.reset()

    def set_position_margin(self, margin: float) -> None:
        """Add ``margin`` [m] to every collision row from the next solve on (0: eqs. (26)-(28)).

        The vehicle's own position uncertainty (docs/navigation.md "Collision margins");
        in the robust form it widens the radii as a declared bound does (docs/safety.md).
        """
        self._position_margin = float(margin)
        self._prediction_data = self._prediction_data._replace(
            threshold=self._ca_threshold + float(margin)
        )

    def reset(self) -> None:
        """Forget the previous plan (the next solve uses the frozen J and no warm start)."""
        super().reset()
        self._prev_y_plan: FloatArray | None = None
        self._prev_cold = True
        """The previous plan is the first (no plan before it): nothing commits to it (A4)."""
        self._plan_from_qp = False
        self._breach_margin = 0.0
        """m: how far this vehicle may be outside what its receivers hold of it, sqrt(3)
        times its last plan's breach of the broadcast box; its robust rows answer for it
        (docs/safety.md "Broadcast commitment")."""
        if self._soft is not None:
            self._soft.reset()

    def memory(self) -> LoopMemory:
        """A copy of what the loop keeps of its last solve (its output plan too)."""
        y_plan = self._prev_y_plan
        return (
            super()
            .memory()
            ._replace(
                y_plan=None if y_plan is None else y_plan.copy(),
                from_qp=self._plan_from_qp,
                cold=self._prev_cold,
            )
        )

    def restore(self, memory: LoopMemory, steps: int) -> None:
        """As :meth:`LoopCore.restore`; the output plan is shifted too, so that the next
        plan is linearised around and committed to (A4) the plan the vehicle flew."""
        super().restore(memory, steps)
        y_plan = memory.y_plan
        self._prev_y_plan = None if y_plan is None else shifted(y_plan, steps)
        self._plan_from_qp = memory.from_qp
        self._prev_cold = memory.cold

    def solve(
        self,
        eta: ArrayLike,
        v_prev: ArrayLike,
        y_f: ArrayLike | None,
        neighbours: Sequence[Neighbour] = (),
        others: Sequence[ArrayLike] | FloatArray = (),
        *,
        ages: NDArray[np.int64] | None = None,
        position_bounds: FloatArray | None = None,
        cold: NDArray[np.bool_] | None = None,
        caps: FloatArray | None = None,
        broadcast: Broadcast | None = None,
        pruned: int = 0,
    ) -> OuterResult:
        """Solve the outer QP (32) at time k and return the move (33) and the plan.

        Parameters
        ----------
        eta : array_like, shape (5,)
            Current pose eta(k).
        v_prev : array_like, shape (5,)
            Previous command v(k-1) (the x_ieta state); (24) holds for it in normal use.
        y_f : array_like, shape (Np, 5), or None
            ``eta_r + r_if`` at k+1..k+Np (psi unwrapped); None when the vehicle does not
            hear the virtual leader (no y_if term in (30)).
        neighbours : sequence of (y_j, r_ij, a_ij)
            Each neighbour's predicted outputs at k+1..k+Np (its previous plan, already
            shifted by the caller), the offset ``r_ij`` (5,) and the weight ``a_ij >= 0``.
        others : sequence of array_like, shape (Np, 3), or ndarray, shape (n_o, Np, 3)
            Nominal positions at k+1..k+Np of every vehicle that might come within r_d
            (neighbours or not), for collision avoidance.
        ages, position_bounds, cold, caps : ndarray, shape (n_o,), optional
            Robust form (docs/safety.md), per plan in ``others``: its age in periods
            (default 1), its sender's declared position bound [m] (default 0), whether it
            is its sender's first plan ("Cold start") and its sender's broadcast commitment
            as a bound [m] (inf: none; "Broadcast commitment").
        broadcast : Broadcast, optional
            Robust form: the broadcast commitment this vehicle keeps (hard rows).
        pruned : int
            Robust form: plans left out of ``others`` as too far for any row
            (:func:`~auvdmpc.mpc.safety.plans_apart`); the backup answers for them.

        Returns
        -------
        OuterResult

        Raises
        ------
        ValueError
            For arguments of the wrong shape or with non-finite values.
        """
        Np = self._Np
        eta = load_into(self._eta, "eta", eta)
        v_prev = load_into(self._v_prev, "v_prev", v_prev)
        y_f = None if y_f is None else checked_shape("y_f", y_f, (Np, 5))
        # combined weight (5,) and weighted target sum (Np, 5) of the terms of (30)
        weight, weighted = self._terms.combine(eta, y_f, neighbours)
        others_arr = (
            others
            if type(others) is np.ndarray
            and others.shape[1:] == (Np, 3)
            and others.dtype is FLOAT64
            else stack_others(others, Np)
        )
        previous, plan_use = self._linearisation()
        self._reserve_collision_rows(others_arr.shape[0] * Np if self._collision_on else 0)
        outcome, n_ca = _outer_prediction(
            eta, v_prev, weighted, weight, previous, plan_use, others_arr, self._ca_A,
            self._ca_lower, *self._prediction_data,
        )  # fmt: skip
        if outcome == NOT_FINITE:
            raise ValueError("eta, v_prev, y_f, neighbours: expected finite values")
        radii = None
        slack_of_row = None
        if self.safety is not None and (others_arr.shape[0] or pruned):
            n_ca, radii = self._robust_rows(others_arr, ages, position_bounds, cold, caps)
            slack_of_row = self._ca_slack[:n_ca]
        A_ca = self._ca_A[:n_ca]
        lower = self._ca_lower[:n_ca]
        if slack_of_row is not None and n_ca:
            A_ca, lower, slack_of_row = with_worst_slack(A_ca, lower, slack_of_row)
        broadcast = broadcast if self.safety is not None else None
        # commitment rows rarely bind: solved without them first (_solve_committed)
        qp = PeriodQp(outcome == BLOCKS_FILLED, eta, v_prev, A_ca, lower, slack_of_row)
        result, v_plan, y_plan = self._solve_committed(qp, broadcast)
        action = _NO_ACTION
        if radii is not None:
            action, v_plan, y_plan = self._backup(
                result, eta, v_prev, v_plan, y_plan, others_arr, radii
            )
        stats = self._conclude(result, v_plan)
        self._plan_from_qp = result.ok
        self._prev_cold = self._prev_y_plan is None
        self._prev_y_plan = y_plan
        if action in BRAKING_ACTIONS:
            self._prev_z = None  # the decision no longer describes the plan applied
        breach = self._note_breach(y_plan, broadcast)
        return OuterResult(v_plan[0].copy(), v_plan, y_plan, stats, n_ca, action, breach)

    def _note_breach(self, y_plan: FloatArray, broadcast: Broadcast | None) -> float:
        """The plan's breach of the broadcast box [m] (NaN: no box); sqrt(3) times it is
        the next period's breach margin (docs/safety.md "Broadcast commitment")."""
        if broadcast is None:
            self._breach_margin = 0.0
            return math.nan
        breach = broadcast_breach(y_plan, broadcast)
        # a point beyond the box by b per axis is within sqrt(3) b of the receivers' sphere
        self._breach_margin = math.sqrt(3.0) * breach if breach > 0.0 else 0.0
        return breach

    def _reserve_collision_rows(self, capacity: int) -> None:
        """Grow the buffers of the collision rows (26)-(28) to ``capacity`` rows."""
        if self._ca_A.shape[0] < capacity:
            self._ca_A = np.empty((capacity, self._n_z))
            self._ca_lower = np.empty(capacity)
            self._ca_slack = np.empty(capacity, dtype=np.int64)

    @property
    def collision_plan(self) -> FloatArray | None:
        """The plan the next solve's robust rows are linearised around, before its shift by
        one period (the previous plan; None: the free response, before the first plan)."""
        return self._prev_y_plan

    def _linearisation(self) -> tuple[FloatArray, int]:
        """The plan the prediction is linearised around and how it is used: the previous
        plan (shifted; J along it when it is a plan of the model), else the free response;
        the use as :class:`PlanUse` bits in a plain int (the kernel takes it so)."""
        previous = self._prev_y_plan
        if previous is None:
            return self._free, NO_PLAN
        # the robust form's fallback plan is a plan of the model (its J along it too)
        along = self._jacobian_along_plan and (self._plan_from_qp or self.safety is not None)
        return previous, JACOBIAN_ALONG_PLAN | SHIFTED_PLAN if along else SHIFTED_PLAN

    def _solve_committed(
        self, qp: PeriodQp, broadcast: Broadcast | None = None
    ) -> tuple[SolveOutcome, FloatArray, FloatArray]:
        """The QP without the commitment rows, again with them (A4 and the broadcast
        commitment) if its plan breaks either; the outcome and its velocity and output plans.

        The rows rarely bind: a solution that meets them is the optimum with them too (a
        convex QP)."""
        eta, v_prev = qp.eta, qp.v_prev
        result = self._solve_qp(qp, None)
        v_plan, y_plan = self._plans(result, eta, v_prev)
        # (a failed relaxed QP is not solved again: the rows can only make it harder)
        if broadcast is None and self._commitment <= 0.0:
            return result, v_plan, y_plan  # no commitment rows (the default): one solve
        # the QP's plan must keep the box narrowed by the reserve (docs/safety.md)
        short = 0.0 if broadcast is None else broadcast_breach(y_plan, broadcast, reserved=True)
        if not result.ok or (short <= 0.0 and self._keeps_commitment(eta, y_plan)):
            return result, v_plan, y_plan
        relaxed = (result, v_plan, y_plan)
        hard = self._commitment_rows(eta, broadcast)
        if hard is None:
            return relaxed
        result = self._solve_qp(qp, hard)
        if result.ok or broadcast is None:
            return result, *self._plans(result, eta, v_prev)
        return self._least_breach(qp, broadcast, result)

    def _least_breach(
        self, qp: PeriodQp, broadcast: Broadcast, failed: SolveOutcome
    ) -> tuple[SolveOutcome, FloatArray, FloatArray]:
        """No QP plan keeps the broadcast box narrowed by the reserve (docs/safety.md
        "Broadcast commitment"). In this order: the previous plan replayed from the measured
        pose (the fallback, declared as flown), which keeps the box while the re-anchoring
        stays within the reserve; a QP plan within the box; one within the box widened by
        the replay's excess less the recovery per lead after lead 2 (back into the box as
        fast as the increments allow); one widened by it at every lead (never further out
        than the replay); else the replay. Never the plan solved without the box, nor
        braking out of it: receivers count on the box (A5)."""
        v_replay, y_replay = self._plans(failed, qp.eta, qp.v_prev)
        excess = broadcast_breach(y_replay, broadcast)
        if excess <= 0.0:
            return failed, v_replay, y_replay
        box = broadcast._replace(reserve=0.0)
        for widening, after in ((0.0, None), (excess, self._recovery_steps), (excess, None)):
            result = self._box_qp(qp, box, widening, after)
            if result is not None:
                return result, *self._plans(result, qp.eta, qp.v_prev)
        return failed, v_replay, y_replay

    def _box_qp(
        self,
        qp: PeriodQp,
        broadcast: Broadcast,
        widening: float,
        after: NDArray[np.int64] | None = None,
    ) -> SolveOutcome | None:
        """The QP with the broadcast box widened by ``widening`` [m], less the recovery per
        lead times ``after`` (per lead) when given; None when it has no solution."""
        extra = np.full(self._Np, widening)
        if after is not None:
            extra = np.maximum(widening - self._recovery * after, 0.0)
        result = self._solve_qp(qp, self._commitment_rows(qp.eta, broadcast, extra))
        return result if result.ok else None

    def _plans(
        self, result: SolveOutcome, eta: FloatArray, v_prev: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The velocity and output plans of a solved QP, else the fallback plans."""
        if not result.ok:
            return self._fallback_plan(eta, v_prev)
        Np = self._Np
        v_plan = np.empty((Np, 5))
        y_plan = np.empty((Np, 5))
        plans_from_decision(result.z, v_prev, v_plan, y_plan, *self._plan_args)
        return v_plan, y_plan

    def _keeps_commitment(self, eta: FloatArray, y_plan: FloatArray) -> bool:
        """Whether ``y_plan`` keeps the commitment to the previous plan (or there is none)."""
        previous = self._committed_to()
        if previous is None:
            return True
        return bool(commitment_kept(y_plan, previous, eta, self._commitment))

    def _solve_qp(
        self, qp: PeriodQp, hard: tuple[FloatArray, FloatArray, FloatArray] | None
    ) -> SolveOutcome:
        """The QP of this period, by blocks (the kernel filled them) or whole."""
        _, _, v_prev, A_ca, lower, slack_of_row = qp
        self._last_problem = None
        self._last_inputs = (v_prev, A_ca, lower, hard, slack_of_row)
        if qp.blocks:
            soft = self._soft
            if soft is not None and (A_ca.shape[0] or hard is not None):
                return self._solve_blocks(soft.fill(A_ca, lower, hard, slack_of_row))
            return self._solve_blocks()
        return self._solve_whole(v_prev, A_ca, lower, hard, slack_of_row)

    def _robust_rows(
        self,
        others: FloatArray,
        ages: NDArray[np.int64] | None,
        position_bounds: FloatArray | None,
        cold: NDArray[np.bool_] | None,
        caps: FloatArray | None = None,
    ) -> tuple[int, FloatArray]:
        """The robust rows (docs/safety.md) into the collision buffers, and their radii."""
        assert self.safety is not None
        Np = self._Np
        if others.shape[0] == 0:  # every plan heard was left out (solve's pruned): no row
            return 0, np.empty((0, Np))
        if self._prev_y_plan is not None:
            own = np.empty((Np, 3))
            shift_and_hold(own, self._prev_y_plan, 1)
        else:
            own = self._free[:, :3].copy()
        gamma = self._gamma2.reshape(Np, 5, -1)
        return robust_rows(
            self.safety, own, others, ages, position_bounds, self._free, gamma, self._ca_A,
            self._ca_lower, self._position_margin + self._breach_margin, cold, caps,
            self._ca_slack,
        )  # fmt: skip

    def _commitment_rows(
        self, eta: FloatArray, broadcast: Broadcast | None = None, extra: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """The commitment A4 (docs/safety.md) against the previous plan and the broadcast
        commitment against the last broadcast, stacked, or None (neither)."""
        gamma = self._gamma2.reshape(self._Np, 5, -1)
        parts = []
        previous = self._committed_to()
        if previous is not None:
            parts.append(commitment_rows(gamma, self._free, previous, eta, self._commitment))
        if broadcast is not None:
            parts.append(broadcast_rows(gamma, self._free, broadcast, extra))
        if not parts:
            return None
        if len(parts) == 1:
            return parts[0]
        C, lo, hi = (np.concatenate(rows) for rows in zip(*parts, strict=True))
        return np.ascontiguousarray(C), lo, hi

    def _committed_to(self) -> FloatArray | None:
        """The previous plan when this period's plan is committed to it (A4), else None: no
        commitment, no previous plan, or the previous plan was the first (docs/safety.md
        "Cold start": made blind and with the frozen J, receivers do not count on it)."""
        if self._commitment <= 0.0 or self._prev_cold:
            return None
        return self._prev_y_plan

    def _backup(
        self,
        result: SolveOutcome,
        eta: FloatArray,
        v_prev: FloatArray,
        v_plan: FloatArray,
        y_plan: FloatArray,
        others: FloatArray,
        radii: FloatArray,
    ) -> tuple[SafetyAction, FloatArray, FloatArray]:
        """The safety action and the plans to apply (the braking plan when it is safer,
        :attr:`SafetyAction.BRAKE_UNCOMMITTED` when it leaves the commitment box A4); a
        failed QP's fallback that breaks the commitment is :attr:`SafetyAction.UNCOMMITTED`."""
        assert self.safety is not None
        if result.ok and not result.slack > self.safety.tolerance:
            return _NO_ACTION, v_plan, y_plan  # the rows held (SafetyLayer.backup's first case)
        # a failed QP (the fallback plan) has rows nobody checked: as violated
        slack = result.slack if result.ok else math.inf
        choice, v_brake, y_brake = self.safety.backup(
            slack, eta, v_prev, y_plan, others, radii, self._committed_to()
        )
        if v_brake is not None and y_brake is not None:
            return choice.action, v_brake, y_brake
        if not result.ok and not self._keeps_commitment(eta, y_plan):
            return SafetyAction.UNCOMMITTED, v_plan, y_plan
        return choice.action, v_plan, y_plan

    def _soft_rows(
        self, A_ca: FloatArray, lower: FloatArray, slack_of_row: NDArray[np.int64] | None
    ) -> tuple[SoftRows, ...]:
        """The collision rows as soft blocks: one (eqs. (26)-(28)), or one per slack of
        ``slack_of_row`` (the robust rows: one per neighbour and one of them all,
        :func:`~auvdmpc.mpc.soft.with_worst_slack`)."""
        col = self.settings.collision
        if A_ca.shape[0] == 0:
            return (self._no_rows,)
        if slack_of_row is None:
            return (SoftRows(A_ca, lower, col.penalty, col.slack_weight),)
        return grouped_rows(A_ca, lower, slack_of_row, col.penalty, col.slack_weight)

    def _full_problem(
        self,
        v_prev: FloatArray,
        A_ca: FloatArray,
        lower: FloatArray,
        hard: tuple[FloatArray, FloatArray, FloatArray] | None = None,
        slack_of_row: NDArray[np.int64] | None = None,
    ) -> tuple[QpProblem, tuple[int, ...]]:
        """The whole QP (32) of the current buffers, with the collision slacks if any
        (:meth:`_soft_rows`) and the commitment rows ``hard`` (docs/safety.md) after the
        bound rows."""
        n_z = self._basis.n_parameters
        H = np.empty((n_z, n_z))
        f = np.empty(n_z)
        weighted_gram(self._gamma2, self._row_weight, self._error, self._R, self._work, H, f)
        bl, bu = self._bounds.row_bounds(v_prev)
        A = self._bounds.A
        if hard is not None:
            A = np.vstack([A, hard[0]])
            bl = np.concatenate([bl, hard[1]])
            bu = np.concatenate([bu, hard[2]])
        return soft_problem(
            H,
            f,
            self._bounds.z_lower,
            self._bounds.z_upper,
            A,
            bl,
            bu,
            self._soft_rows(A_ca, lower, slack_of_row),
        )

    def _fallback_plan(self, eta: FloatArray, v_prev: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Shifted previous plan (v(k) = previous v_plan[1]), else v(k-1) held; clipped.

        The predicted outputs follow the fallback velocities through this period's
        prediction model, ``y(k+l) = eta + sum_{m<l} Ts J_m v(k+m)``: the plan a vehicle
        declares is the one it executes (docs/safety.md A1), also under a commitment, which
        the replayed moves keep to within the attitude re-anchoring the box allows (A4).
        """
        v_plan = self._held_plan(v_prev)
        step_jac = np.diff(self._cum_jac, axis=0)
        y_plan = eta + np.cumsum(np.einsum("mij,mj->mi", step_jac, v_plan), axis=0)
        return v_plan, y_plan
