"""What the outer, inner and single loops share: the loop's structure (basis, bounds,
weight, warm-start shift, block split), argument checks, the whole-QP solve, clipping of
the applied move, the plans of a solved decision and the fallback to the shifted previous
plan (shift-and-hold).

Each loop module (:mod:`~auvdmpc.mpc.outer_loop`, :mod:`~auvdmpc.mpc.inner_loop`,
:mod:`~auvdmpc.mpc.single_loop`) keeps only its own model, prediction and cost; the rules
that keep the applied move within its bounds and the solvers from raising live here, once.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvdmpc.mpc.blocks import TRANSLATION_ROTATION, BlockLayout, BlockSolver, block_layout
from auvdmpc.mpc.laguerre import laguerre_shift_matrix
from auvdmpc.mpc.prediction import (
    IncrementBasis,
    IncrementConstraints,
    increment_constraints,
    laguerre_increment_basis,
    move_blocking_basis,
)
from auvdmpc.mpc.qp import (
    DaqpSolver,
    DaqpWorkspace,
    QpProblem,
    QpSolution,
    QPSolver,
    SolveStats,
)
from auvdmpc.mpc.settings import (
    InnerLoopSettings,
    LaguerreSettings,
    OuterLoopSettings,
    SingleLoopSettings,
)
from auvdmpc.mpc.soft import SoftRows
from auvdmpc.mpc.views import ControllerViews
from auvdmpc.vehicle.parameters import VehicleParameters

FloatArray = NDArray[np.float64]


@njit(cache=True)
def clip_into(
    out: FloatArray,
    value: FloatArray,
    previous: FloatArray,
    increment_lower: FloatArray,
    increment_upper: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
) -> None:
    """Clip a move into ``[lower, upper]`` and ``previous + [increment_lower, increment_upper]``.

    Exact whenever ``previous`` itself lies in ``[lower, upper]`` (the intersection is then
    non-empty because the increment interval contains 0). Otherwise the increment bound
    wins and the move goes as far towards the amplitude interval as it allows. ``out`` may
    be ``value`` (each entry is read before it is written).
    """
    for p in range(value.shape[0]):
        inc_lo = previous[p] + increment_lower[p]
        inc_hi = previous[p] + increment_upper[p]
        v = min(max(value[p], max(lower[p], inc_lo)), min(upper[p], inc_hi))
        out[p] = min(max(v, inc_lo), inc_hi)


@njit(cache=True)
def shift_and_hold(out: FloatArray, plan: FloatArray, steps: int) -> None:
    """The first ``out.shape[1]`` columns of ``plan`` shifted by ``steps >= 0`` samples, the
    last sample held, into ``out`` (``plan``'s length): ``out[l] = plan[min(l + steps, n - 1)]``
    (docs/decisions.md "Communication"; the fallback plan of every loop).

    Returns nothing: a compiled function that returns an array boxes it for Python, 1.5 us
    per call from Python, three times the shift itself (BENCHMARKS.md "Side by side").
    """
    n, cols = out.shape
    last = plan.shape[0] - 1
    for l in range(n):
        row = min(l + steps, last)
        for c in range(cols):
            out[l, c] = plan[row, c]


def make_basis(Np: int, Nc: int, laguerre: LaguerreSettings | None) -> IncrementBasis:
    """Standard (Nc) or Laguerre (whole Np) increment basis of a loop."""
    if laguerre is None:
        return move_blocking_basis(5, Np, Nc)
    return laguerre_increment_basis(np.array(laguerre.a), np.array(laguerre.M), Np)


@dataclass(frozen=True, eq=False)
class LoopStructure:
    """What a loop's settings fix, shared by every controller built with equal settings.

    A fleet's controllers then read one copy of these arrays (they stay in cache: at 256
    AUVs a copy per vehicle made every solve a cache miss, BENCHMARKS.md). Nothing here
    is written after construction; a controller takes its own buffers of ``layout``
    (:meth:`auvdmpc.mpc.blocks.BlockLayout.with_own_buffers`).
    """

    basis: IncrementBasis
    bounds: IncrementConstraints
    R: FloatArray
    """Decision weight bar R (read-only)."""
    shift: FloatArray
    """Warm-start shift of the decision vector (read-only)."""
    layout: BlockLayout | None
    """Exact split into translation and rotation blocks (None if the QP does not split)."""


@functools.lru_cache(maxsize=64)
def loop_structure(
    Np: int,
    Nc: int,
    laguerre: LaguerreSettings | None,
    samples: tuple[int, ...] | None,
    increment_bounds: tuple[tuple[float, ...], tuple[float, ...]],
    amplitude_bounds: tuple[tuple[float, ...], tuple[float, ...]],
    R: tuple[float, ...],
) -> LoopStructure:
    """Basis, bound rows, weight, warm-start shift and block split of a loop (cached).

    The arguments are the settings' own (hashable) fields: the two loops and the single
    loop pass theirs (velocity or force bounds as the amplitude bounds).
    """
    basis = make_basis(Np, Nc, laguerre)
    bounds = increment_constraints(basis, samples, *increment_bounds, *amplitude_bounds)
    weight = increment_weight(basis, R, laguerre)
    shift = warm_start_shift(basis, laguerre)
    weight.flags.writeable = False
    shift.flags.writeable = False
    layout = block_layout(basis.input_of_column, bounds, weight, TRANSLATION_ROTATION, 5)
    return LoopStructure(basis, bounds, weight, shift, layout)


def structure_of(
    settings: OuterLoopSettings | InnerLoopSettings | SingleLoopSettings,
    amplitude_bounds: tuple[tuple[float, ...], tuple[float, ...]],
) -> LoopStructure:
    """:func:`loop_structure` of a loop's settings, with its amplitude (velocity or force)
    bounds."""
    s = settings
    return loop_structure(
        s.Np,
        s.Nc,
        s.laguerre,
        s.constraint_sample_indices,
        (s.du_min, s.du_max),
        amplitude_bounds,
        s.R,
    )


def increment_weight(
    basis: IncrementBasis, R: ArrayLike, laguerre: LaguerreSettings | None
) -> FloatArray:
    """Decision-vector weight: bar R of (32)/(42), R on K (52), or R on the increments.

    For ``laguerre.weight == 'parameters'`` every entry of ``K^p`` gets ``R_p`` (eq. 52,
    which equals the infinite-horizon sum of the R-weighted increments by (44)); for
    ``'increments'`` the actual increments over the horizon are weighted,
    ``E^T diag(R, ..., R) E``.
    """
    R = np.asarray(R, dtype=float)
    if laguerre is not None and laguerre.weight == "increments":
        E = basis.matrix
        return E.T @ (np.tile(R, basis.horizon)[:, None] * E)
    return np.diag(R[basis.input_of_column])


def warm_start_shift(basis: IncrementBasis, laguerre: LaguerreSettings | None) -> FloatArray:
    """Matrix mapping a decision vector to the one of its increments shifted by one step.

    Standard form: ``[du(k+1); ...; du(k+Nc-1); 0]``; Laguerre form: ``blockdiag(Xi_p^T)``
    (:func:`auvdmpc.mpc.laguerre.laguerre_shift_matrix`).
    """
    if laguerre is not None:
        return laguerre_shift_matrix(np.array(laguerre.a), np.array(laguerre.M))
    n_z = basis.n_parameters
    return np.eye(n_z, k=basis.n_inputs)


def solve_safely(solver: QPSolver, *args: object) -> QpSolution:
    """Call ``solver.solve``; anything it raises becomes a failed :class:`QpSolution`."""
    try:
        solution = solver.solve(*args)  # type: ignore[arg-type]
    except Exception as exc:  # a solver failure never raises out of a controller
        return QpSolution(None, False, f"error: {type(exc).__name__}: {exc}", -1, 0.0, -1)
    if not isinstance(solution, QpSolution):
        return QpSolution(
            None, False, f"error: solver returned {type(solution).__name__}", -1, 0.0, -1
        )
    return solution


@dataclass(slots=True)
class SolveOutcome:
    """What a loop's QP solve gave (whole QP or blocks), before the plans are formed.

    A plain record, as :class:`~auvdmpc.mpc.qp.SolveStats`: built once or twice per loop
    and period, where a NamedTuple costs three times as much (0.64 against 0.2 us,
    BENCHMARKS.md "Side by side").
    """

    ok: bool
    """Whether the solver returned a usable solution (else the loop falls back)."""
    status: str
    iterations: int
    solve_time: float
    active_set_size: int
    z: FloatArray
    """The decision vector (n_z,) (empty when not ok)."""
    slack: float
    """The slack of the loop's soft rows (0 when there are none or not ok)."""


def warm_vector(problem: QpProblem, shifted: FloatArray | None, n_z: int) -> FloatArray | None:
    """The primal guess of a whole QP: ``shifted`` for the decision, 0 for the slacks."""
    if shifted is None:
        return None
    warm = np.zeros(problem.n_variables)
    warm[:n_z] = shifted
    return warm


def slack_at(x: FloatArray, index: int) -> float:
    """The slack at ``index`` of a solution (clipped at 0), or 0 when ``index < 0``
    (:func:`auvdmpc.mpc.soft.soft_problem`'s "no such block")."""
    return max(float(x[index]), 0.0) if index >= 0 else 0.0


def usable(solution: QpSolution, problem: QpProblem) -> bool:
    """Whether a solution is one the loop may apply (success, right size)."""
    x = solution.x
    return solution.success and x is not None and x.shape == (problem.n_variables,)


def solve_decision(
    solver: QPSolver,
    problem: QpProblem,
    shifted: FloatArray | None,
    n_z: int,
    slack_index: tuple[int, ...],
) -> SolveOutcome:
    """Solve a whole controller QP warm-started from ``shifted`` and unpack it: the first
    ``n_z`` variables and the largest of the slacks at ``slack_index``
    (:func:`~auvdmpc.mpc.soft.soft_problem`'s). Never raises (:func:`solve_safely`).
    """
    solution = solve_safely(solver, problem, warm_vector(problem, shifted, n_z))
    x = solution.x
    ok = usable(solution, problem)
    z = np.empty(0)
    slack = 0.0
    if ok and x is not None:
        z = x[:n_z].copy()
        slack = max((slack_at(x, index) for index in slack_index), default=0.0)
    return SolveOutcome(
        ok,
        solution.status,
        solution.iterations,
        solution.solve_time,
        solution.active_set_size,
        z,
        slack,
    )


#: The dtype of a float64 array, compared by identity in the argument checks: numpy's
#: built-in dtypes are singletons, and ``dtype == np.float64`` costs five times as much
#: (0.14 against 0.03 us, about ten checks per vehicle and period; BENCHMARKS.md "Side by
#: side"). Another float64 dtype object (a byte-swapped one) takes the converting path.
FLOAT64 = np.dtype(np.float64)


def checked_shape(name: str, value: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
    """Return ``value`` as a float array of the given shape, or raise ValueError.

    A float64 array of the right shape is returned as it is (no copy: this runs several
    times per solve). Finiteness is checked later, once, in the compiled kernels, so a NaN
    input is still rejected with a ValueError.
    """
    if type(value) is np.ndarray and value.dtype is FLOAT64 and value.shape == shape:
        return value
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    return arr


#: ``params`` of :func:`check_loop_arguments` for a loop without a vehicle model.
NO_MODEL = object()


def check_loop_arguments(
    settings: object, expected: type, solver: object, params: object = NO_MODEL
) -> None:
    """Raise ValueError naming the argument when a loop is built from the wrong objects:
    ``settings`` not an ``expected``, ``params`` (unless :data:`NO_MODEL`) not a
    :class:`~auvdmpc.vehicle.parameters.VehicleParameters`, ``solver`` without ``solve``."""
    if not isinstance(settings, expected):
        raise ValueError(f"settings: expected {expected.__name__}, got {type(settings).__name__}")
    if params is not NO_MODEL and not isinstance(params, VehicleParameters):
        raise ValueError(f"params: expected VehicleParameters, got {type(params).__name__}")
    if not callable(getattr(solver, "solve", None)):
        raise ValueError(f"solver: expected an object with a solve method, got {solver!r}")


def load_into(buffer: FloatArray, name: str, value: ArrayLike) -> FloatArray:
    """Copy ``value`` into ``buffer`` (same shape, float64) and return the buffer.

    The controllers copy their inputs into their own arrays: the kernels then always see
    writeable C-contiguous inputs (an observer's read-only estimate would otherwise make
    numba compile a second version), and ``last_problem`` can be built from them later.

    Raises
    ------
    ValueError
        When ``value`` does not have the buffer's shape (the message names ``name``).
    """
    if type(value) is np.ndarray and value.dtype is FLOAT64 and value.shape == buffer.shape:
        buffer[...] = value
    else:
        buffer[...] = checked_shape(name, value, buffer.shape)
    return buffer


class KernelOutcome(IntEnum):
    """What a loop's compiled prediction kernel (outer, inner) reports."""

    NOT_FINITE = 0
    """An input or the prediction is not finite (the loop raises ValueError)."""
    BLOCKS_FILLED = 1
    """:func:`auvdmpc.mpc.blocks.fill_blocks` wrote the translation and rotation blocks."""
    WHOLE_QP = 2
    """The QP goes whole to the backend."""


# The outcomes as plain ints, which numba freezes into the kernels.
NOT_FINITE = int(KernelOutcome.NOT_FINITE)
BLOCKS_FILLED = int(KernelOutcome.BLOCKS_FILLED)
WHOLE_QP = int(KernelOutcome.WHOLE_QP)


@njit(cache=True)
def prediction_finite(error: FloatArray, gamma: FloatArray) -> bool:
    """Whether a prediction kernel's error rows and Gamma (same rows) are all finite."""
    for i in range(error.shape[0]):
        if not np.isfinite(error[i]):
            return False
        for c in range(gamma.shape[1]):
            if not np.isfinite(gamma[i, c]):
                return False
    return True


@njit(cache=True)
def plans_from_decision(
    z: FloatArray,
    previous: FloatArray,
    input_plan: FloatArray,
    output_plan: FloatArray,
    cumulative: FloatArray,
    free: FloatArray,
    gamma: FloatArray,
    increment_lower: FloatArray,
    increment_upper: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
) -> None:
    """The plans of a solved QP: inputs ``u(k+l) = u(k-1) + sum_{j<=l} du(k+j)`` and outputs.

    ``input_plan`` (Np, n_u) gets ``previous + cumulative @ z`` with row 0 clipped as
    :func:`clip_into` does (the applied move always satisfies the bounds), ``output_plan``
    (Np, n_y) gets ``free + gamma @ z`` (``gamma`` stacked, shape (Np * n_y, n_z)).
    """
    n_z = z.shape[0]
    Np, n_u = input_plan.shape
    n_y = output_plan.shape[1]
    for l in range(Np):
        for p in range(n_u):
            total = previous[p]
            row = l * n_u + p
            for c in range(n_z):
                total += cumulative[row, c] * z[c]
            input_plan[l, p] = total
        for r in range(n_y):
            total = free[l, r]
            row = l * n_y + r
            for c in range(n_z):
                total += gamma[row, c] * z[c]
            output_plan[l, r] = total
    clip_into(
        input_plan[0], input_plan[0], previous, increment_lower, increment_upper, lower, upper
    )


class FillArguments(NamedTuple):
    """The trailing arguments of the prediction kernels (``_outer_prediction``,
    ``_inner_prediction``): fill flag and the layout's arrays (named as the kernels'
    parameters, checked by a test)."""

    fill: int
    block_index: NDArray[np.int64]
    row_data: FloatArray
    R_flat: FloatArray
    H_flat: FloatArray
    f_flat: FloatArray
    lower_flat: FloatArray
    upper_flat: FloatArray


def fill_arguments(layout: BlockLayout | None) -> FillArguments:
    """:class:`FillArguments` of a layout; without one the kernels get a zero flag and empty
    arrays (never read)."""
    if layout is None:
        empty = np.zeros(0)
        return FillArguments(
            0, np.zeros(0, dtype=np.int64), np.zeros((3, 0)), empty, empty, empty, empty, empty
        )
    return FillArguments(
        1,
        layout.index,
        layout.row_data,
        layout.R_flat,
        layout.H_flat,
        layout.f_flat,
        layout.lower_flat,
        layout.upper_flat,
    )


class PlanArguments(NamedTuple):
    """The trailing arguments of :func:`plans_from_decision` (a loop's fixed arrays)."""

    cumulative: FloatArray
    free: FloatArray
    gamma: FloatArray
    increment_lower: FloatArray
    increment_upper: FloatArray
    lower: FloatArray
    upper: FloatArray


class LoopMemory(NamedTuple):
    """What a loop keeps of one solve (:meth:`LoopCore.memory`): enough to go on as if
    the vehicle had flown that solve's plan since, when the later solves were never
    applied (a missed real-time deadline, docs/protocol.md "Deadline misses")."""

    input_plan: FloatArray | None
    """The input plan (v or tau, (Np, 5)), row 0 the applied move."""
    y_plan: FloatArray | None = None
    """The output plan y(k+1..k+Np) (outer and single loop)."""
    from_qp: bool = False
    """The plan came from a solved QP (not a fallback)."""
    cold: bool = True
    """The plan was the first (outer loop: nothing commits to it, docs/safety.md)."""


def shifted(plan: FloatArray, steps: int) -> FloatArray:
    """``plan`` shifted by ``steps >= 0`` samples, its last sample held (a new array)."""
    out = np.empty_like(plan)
    shift_and_hold(out, plan, steps)
    return out


class LoopCore(ControllerViews):
    """The memory and the solve path the three loops share.

    A loop calls :meth:`_set_up_core` in its constructor; it then has its structure
    (basis, bound rows, weight, warm-start shift), the bounds of its applied move, the
    block solver (with a DAQP backend, when the QP splits), and the memory of its previous
    solve: the input plan (v or tau) and the decision z. Every solve ends in
    :meth:`_conclude`, which keeps that memory and counts fallbacks; a loop whose QP
    failed applies :meth:`_held_plan` (the shifted previous plan, else the previous input
    held, clipped).
    """

    settings: OuterLoopSettings | InnerLoopSettings | SingleLoopSettings

    def _set_up_core(
        self,
        settings: OuterLoopSettings | InnerLoopSettings | SingleLoopSettings,
        solver: QPSolver,
        amplitude_bounds: tuple[tuple[float, ...], tuple[float, ...]],
        split: bool,
    ) -> None:
        """Structure, move bounds and (if ``split`` and the backend is DAQP) the blocks."""
        self.settings = settings
        self._solver = solver
        structure = structure_of(settings, amplitude_bounds)
        self._basis, self._bounds = structure.basis, structure.bounds
        self._R, self._shift = structure.R, structure.shift
        self._du_min = np.array(settings.du_min)
        self._du_max = np.array(settings.du_max)
        self._lower = np.array(amplitude_bounds[0])
        self._upper = np.array(amplitude_bounds[1])
        n_z = self._n_z = self._basis.n_parameters
        self._no_rows = SoftRows(np.zeros((0, n_z)), np.zeros(0), 0.0, 1.0)
        self._layout: BlockLayout | None = None
        self._blocks: BlockSolver | None = None
        if split and isinstance(solver, DaqpSolver) and structure.layout is not None:
            self._layout = structure.layout.with_own_buffers()
            if self._layout is not None:
                self._blocks = BlockSolver(self._layout, solver)
        self._last_problem: QpProblem | None = None
        self._last_inputs: tuple[Any, ...] | None = None

    def reset(self) -> None:
        """Forget the previous plan and warm start."""
        self._prev_plan: FloatArray | None = None
        self._prev_z: FloatArray | None = None
        self._fallbacks = 0
        self._last_problem = None
        self._last_inputs = None
        if self._blocks is not None:
            self._blocks.reset()

    def memory(self) -> LoopMemory:
        """A copy of what the loop keeps of its last solve."""
        plan = self._prev_plan
        return LoopMemory(None if plan is None else plan.copy())

    def restore(self, memory: LoopMemory, steps: int) -> None:
        """Go on as if the solves after ``memory``'s had replayed its plan: the memory of
        the last solve becomes that plan shifted by ``steps`` periods (>= 0), without a warm
        start (the decision is not that of the plan)."""
        plan = memory.input_plan
        self._prev_plan = None if plan is None else shifted(plan, steps)
        self._prev_z = None

    def _warm_start(self) -> FloatArray | None:
        """The shifted previous decision (the candidate of Section 3.5), or None."""
        return None if self._prev_z is None else self._shift @ self._prev_z

    def _solve_whole(self, *inputs: Any) -> SolveOutcome:
        """Solve the whole QP (the loop's ``_full_problem(*inputs)``) with the backend."""
        problem, slack_index = self._full_problem(*inputs)
        self._last_problem = problem
        n_z = self._basis.n_parameters
        return solve_decision(self._solver, problem, self._warm_start(), n_z, slack_index)

    def _solve_blocks(self, soft: DaqpWorkspace | None = None) -> SolveOutcome:
        """Solve the translation and rotation blocks; ``soft`` replaces the translation
        block (it carries a slack as last variable)."""
        blocks = self._blocks
        assert blocks is not None
        z = np.empty(self._n_z)
        ok, status, iterations, solve_time, active, first = blocks.solve(z, self._warm_start, soft)
        slack = 0.0
        if ok and first is not None:  # the largest of its slacks (one per neighbour, robust)
            assert self._layout is not None
            slack = max(float(first[self._layout.cols[0].size :].max()), 0.0)
        return SolveOutcome(ok, status, iterations, solve_time, active, z, slack)

    def _clip(self, move: FloatArray, previous: FloatArray) -> None:
        """Clip the applied ``move`` in place into its bounds (eqs. (24)-(25), (38)-(39)):
        in place because a compiled function that returns an array boxes it, 1.5 us per
        call (BENCHMARKS.md "Side by side")."""
        clip_into(move, move, previous, self._du_min, self._du_max, self._lower, self._upper)

    def _held_plan(self, previous: FloatArray) -> FloatArray:
        """The fallback input plan: the previous plan shifted by one step and held at its
        end, else ``previous`` (u(k-1)) held; row 0 clipped into the bounds."""
        Np = self.settings.Np
        if self._prev_plan is not None:
            plan = np.empty((Np, previous.shape[0]))
            shift_and_hold(plan, self._prev_plan, 1)
        else:
            plan = np.tile(previous, (Np, 1))
        self._clip(plan[0], previous)
        return plan

    def _conclude(self, result: SolveOutcome, input_plan: FloatArray) -> SolveStats:
        """Keep the input plan and the decision (None after a fallback, which is counted)
        and return the solve's statistics."""
        self._prev_plan = input_plan
        if result.ok:
            self._prev_z = result.z
            slack = result.slack
        else:
            self._prev_z = None
            self._fallbacks += 1
            slack = 0.0
        return SolveStats(
            result.status,
            result.iterations,
            result.solve_time,
            result.active_set_size,
            slack,
            not result.ok,
        )
