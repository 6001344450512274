"""Outer-loop (kinematic) distributed MPC of one vehicle, eqs. (18)-(33).

State ``x = [eta(k); v(k-1)]``, inputs the velocity increments ``du(k+j)``; the
prediction (19)-(23) evaluates J along the vehicle's own previous plan shifted by one
step (PAPER_NOTES "Outer loop"; ``jacobian='frozen'`` gives the paper's J(eta(k))). The
cost (30) weighs the tracking error to ``y_if`` with Q_f, the error to every neighbour's
shifted plan plus ``r_ij`` with ``a_ij Q_n`` and the increments with R (on K for the
Laguerre form, eq. (52)). The bounds (24)-(25) hold at every sample of the horizon (or at
``constraint_samples``). Collision avoidance (26)-(28) is linearised around the nominal
sequences and soft (:func:`collision_rows`). The applied ``v(k)`` of (33) always satisfies
(24)-(25): the QP's answer is clipped into the bounds (solver tolerance leaves excursions
of order 1e-12) and, if the solver fails, the shifted previous plan or the held previous
command is used instead, clipped too.

Solve path (issue "Speed"). One compiled kernel forms the prediction, the cost terms, the
collision rows and, with a DAQP backend, the two exact blocks of the QP (translation and
rotation, :mod:`auvdmpc.mpc.blocks`); a block whose unconstrained minimiser satisfies its
bounds is solved by that check, the others by their own persistent DAQP model. Any other
backend (cvxpy, qpsolvers, a wrapper) gets the whole QP (:attr:`OuterLoop.last_problem`,
which is also what the blocks split exactly).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvdmpc.mpc.blocks import (
    TRANSLATION_ROTATION,
    BlockLayout,
    BlockSolver,
    block_layout,
    fill_blocks,
)
from auvdmpc.mpc.laguerre import laguerre_shift_matrix
from auvdmpc.mpc.prediction import (
    IncrementBasis,
    IncrementConstraints,
    increment_constraints,
    integrator_chain_kernel,
    laguerre_increment_basis,
    move_blocking_basis,
)
from auvdmpc.mpc.qp import (
    DaqpSolver,
    DaqpWorkspace,
    QpProblem,
    QpSolution,
    QPSolver,
    SoftRows,
    SolveStats,
    soft_problem,
    weighted_gram,
)
from auvdmpc.mpc.settings import (
    CollisionSettings,
    InnerLoopSettings,
    LaguerreSettings,
    OuterLoopSettings,
    SingleLoopSettings,
)
from auvdmpc.mpc.views import ControllerViews
from auvdmpc.vehicle.parameters import VehicleParameters

FloatArray = NDArray[np.float64]
Neighbour = tuple[ArrayLike, ArrayLike, float]

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def combine_terms(
    sequences: FloatArray,
    offsets: FloatArray,
    weights: FloatArray,
    first: int,
    stop: int,
    eta: FloatArray,
    weighted: FloatArray,
    weight: FloatArray,
) -> None:
    """Combined weight ``sum w`` (5,) and weighted target sum ``sum w t`` (Np, 5) of (30).

    Term t is ``weights[t] * (sequences[t] + offsets[t])`` (diagonal weights: Q_f for
    y_if, a_ij Q_ij for a neighbour), for ``first <= t < stop``. Theta and psi of ``sequence +
    offset`` are shifted by the multiple of 2 pi that puts the first sample within pi of
    the vehicle's own angle (PAPER_NOTES "Reference and formation": angle errors are
    wrapped); one multiple per column keeps an unwrapped reference continuous.
    """
    n_rows = weighted.shape[0]
    for c in range(5):
        weight[c] = 0.0
        for l in range(n_rows):
            weighted[l, c] = 0.0
    for t in range(first, stop):
        sequence = sequences[t]
        offset = offsets[t]
        w = weights[t]
        for c in range(5):
            shift = 0.0
            if c >= 3:
                shift = TWO_PI * math.floor((sequence[0, c] + offset[c] - eta[c]) / TWO_PI + 0.5)
            for l in range(n_rows):
                weighted[l, c] += w[c] * (sequence[l, c] + offset[c] - shift)
            weight[c] += w[c]


class TrackingTerms:
    """The tracking terms of (30) of one solve, stacked for :func:`combine_terms`.

    Shared by the outer loop and the single loop (scheme c). Buffers are reused from
    solve to solve (they grow with the number of neighbours); ``a_ij Q_ij`` is cached per
    distinct graph weight.
    """

    def __init__(self, Np: int, Q_f: FloatArray, Q_n: FloatArray) -> None:
        self.Np = Np
        self._Q_n = np.array(Q_n, dtype=float)
        self._scaled_Q_n: dict[float, FloatArray] = {}
        # slot 0: the y_if term (its offset and weight never change), then the neighbours
        self.sequences = np.empty((2, Np, 5))
        self.offsets = np.zeros((2, 5))
        self.weights = np.empty((2, 5))
        self.weights[0] = Q_f
        self.weight = np.zeros(5)
        """Combined weight of the last :meth:`combine` (5,)."""
        self.weighted = np.zeros((Np, 5))
        """Weighted target sum of the last :meth:`combine` (Np, 5)."""

    def _reserve(self, n_terms: int) -> None:
        if n_terms > self.sequences.shape[0]:
            old = self.weights[0].copy()
            self.sequences = np.empty((n_terms, self.Np, 5))
            self.offsets = np.zeros((n_terms, 5))
            self.weights = np.empty((n_terms, 5))
            self.weights[0] = old

    def combine(
        self, eta: FloatArray, y_f: FloatArray | None, neighbours: Sequence[Neighbour]
    ) -> tuple[FloatArray, FloatArray]:
        """Combined weight (5,) and weighted target sum (Np, 5) of (30).

        ``y_f`` (Np, 5) is ``eta_r + r_if`` (None: the vehicle does not hear the leader,
        no y_if term); each neighbour is ``(y_j, r_ij, a_ij)``. The returned arrays are
        this object's buffers, overwritten by the next call.

        Raises
        ------
        ValueError
            For a neighbour that is not a triple, a negative or non-finite a_ij, or a
            sequence or offset of the wrong shape.
        """
        Np = self.Np
        if len(neighbours) + 1 > self.sequences.shape[0]:
            self._reserve(len(neighbours) + 1)
        first = 1
        if y_f is not None:
            self.sequences[0] = y_f
            first = 0
        count = 1
        for j, item in enumerate(neighbours):
            if len(item) != 3:
                raise ValueError(
                    f"neighbours[{j}]: expected (y_j, r_ij, a_ij), got {len(item)} items"
                )
            y_j, r_ij, a_ij = item
            a = float(a_ij)
            if not math.isfinite(a) or a < 0:
                raise ValueError(f"neighbours[{j}]: expected a_ij >= 0, got {a_ij!r}")
            if a == 0.0:
                continue
            scaled = self._scaled_Q_n.get(a)
            if scaled is None:
                scaled = self._scaled_Q_n[a] = a * self._Q_n
            # the names are formatted only for an argument that needs checking
            if not (type(y_j) is np.ndarray and y_j.dtype == np.float64 and y_j.shape == (Np, 5)):
                y_j = checked_shape(f"neighbours[{j}].y_j", y_j, (Np, 5))
            if not (type(r_ij) is np.ndarray and r_ij.dtype == np.float64 and r_ij.shape == (5,)):
                r_ij = checked_shape(f"neighbours[{j}].r_ij", r_ij, (5,))
            self.sequences[count] = y_j
            self.offsets[count] = r_ij
            self.weights[count] = scaled
            count += 1
        combine_terms(
            self.sequences, self.offsets, self.weights, first, count, eta, self.weighted,
            self.weight,
        )  # fmt: skip
        return self.weight, self.weighted


@njit(cache=True)
def _collision_kernel(
    own: FloatArray,
    others: FloatArray,
    free: FloatArray,
    gamma: FloatArray,
    r_d: float,
    threshold: float,
    midpoint: bool,
    A: FloatArray,
    lower: FloatArray,
) -> int:
    n_o, Np, _ = others.shape
    n_z = gamma.shape[2]
    count = 0
    for o in range(n_o):
        for l in range(Np):
            d0 = own[l, 0] - others[o, l, 0]
            d1 = own[l, 1] - others[o, l, 1]
            d2 = own[l, 2] - others[o, l, 2]
            dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if dist >= r_d:
                continue
            if dist < 1e-9:
                # coincident nominal positions: no direction is defined, pick x
                n0, n1, n2 = 1.0, 0.0, 0.0
            else:
                n0, n1, n2 = d0 / dist, d1 / dist, d2 / dist
            if midpoint:
                a0 = 0.5 * (own[l, 0] + others[o, l, 0])
                a1 = 0.5 * (own[l, 1] + others[o, l, 1])
                a2 = 0.5 * (own[l, 2] + others[o, l, 2])
            else:
                a0, a1, a2 = others[o, l, 0], others[o, l, 1], others[o, l, 2]
            for c in range(n_z):
                A[count, c] = n0 * gamma[l, 0, c] + n1 * gamma[l, 1, c] + n2 * gamma[l, 2, c]
            lower[count] = (
                threshold + n0 * (a0 - free[l, 0]) + n1 * (a1 - free[l, 1]) + n2 * (a2 - free[l, 2])
            )
            count += 1
    return count


def collision_rows(
    own: FloatArray,
    others: FloatArray,
    free: FloatArray,
    gamma: FloatArray,
    settings: CollisionSettings,
) -> tuple[FloatArray, FloatArray]:
    """Linearised collision-avoidance rows ``A z >= lower`` of eqs. (26)-(28).

    Xi_i holds every vehicle whose nominal trajectory comes within ``r_d`` of this
    vehicle's nominal at some horizon sample, and a row is imposed at each such sample
    (PAPER_NOTES "Outer loop"). With ``n = (pbar_i - pbar_j) / ||pbar_i - pbar_j||``
    (S = diag(1, 1, 1, 0, 0): positions only) the row is

    * ``'midpoint'``: ``n^T (p_i(k+l) - (pbar_i + pbar_j) / 2) >= r_s / 2 + margin``;
    * ``'paper'`` (27): ``n^T (p_i(k+l) - pbar_j) >= r_s``,

    with ``p_i(k+l) = free[l-1, :3] + gamma[l-1, :3] @ z``.

    Parameters
    ----------
    own : ndarray, shape (Np, 3)
        This vehicle's nominal positions at k+1..k+Np (its previous plan, shifted).
    others : ndarray, shape (n_o, Np, 3)
        The other vehicles' nominal positions at the same samples.
    free : ndarray, shape (Np, n_y)
        Predicted outputs for ``z = 0``; columns 0-2 are the positions.
    gamma : ndarray, shape (Np, n_y, n_z)
        The prediction's Gamma by output sample.
    settings : CollisionSettings

    Returns
    -------
    A : ndarray, shape (r, n_z)
    lower : ndarray, shape (r,)
    """
    n_o, Np = others.shape[0], others.shape[1]
    n_z = gamma.shape[2]
    A = np.empty((n_o * Np, n_z))
    lower = np.empty(n_o * Np)
    midpoint = settings.form == "midpoint"
    threshold = 0.5 * settings.r_s + settings.margin if midpoint else settings.r_s
    count = _collision_kernel(own, others, free, gamma, settings.r_d, threshold, midpoint, A, lower)
    return A[:count], lower[:count]


@njit(cache=True)
def clip_move(
    value: FloatArray,
    previous: FloatArray,
    increment_lower: FloatArray,
    increment_upper: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
) -> FloatArray:
    """Clip a move into ``[lower, upper]`` and ``previous + [increment_lower, increment_upper]``.

    Exact whenever ``previous`` itself lies in ``[lower, upper]`` (the intersection is then
    non-empty because the increment interval contains 0). Otherwise the increment bound
    wins and the move goes as far towards the amplitude interval as it allows.
    """
    out = np.empty(value.shape[0])
    for p in range(value.shape[0]):
        inc_lo = previous[p] + increment_lower[p]
        inc_hi = previous[p] + increment_upper[p]
        v = min(max(value[p], max(lower[p], inc_lo)), min(upper[p], inc_hi))
        out[p] = min(max(v, inc_lo), inc_hi)
    return out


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
        s.Np, s.Nc, s.laguerre, s.constraint_samples, (s.du_min, s.du_max), amplitude_bounds, s.R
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


def solve_decision(
    solver: QPSolver,
    problem: QpProblem,
    shifted: FloatArray | None,
    n_z: int,
    slack_index: int,
) -> tuple[bool, str, int, float, int, FloatArray, float]:
    """Solve a whole controller QP warm-started from ``shifted`` and unpack it.

    Returns (ok, status, iterations, solve time, active-set size, the first ``n_z``
    variables, the slack at ``slack_index`` or 0 when it is negative). Shared by the outer
    and inner loops; never raises (:func:`solve_safely`).
    """
    warm = None
    if shifted is not None:
        warm = np.zeros(problem.n_variables)
        warm[:n_z] = shifted
    solution = solve_safely(solver, problem, warm)
    x = solution.x
    ok = solution.success and x is not None and x.shape == (problem.n_variables,)
    z = np.empty(0)
    slack = 0.0
    if ok and x is not None:
        z = x[:n_z].copy()
        slack = max(float(x[slack_index]), 0.0) if slack_index >= 0 else 0.0
    return (
        ok,
        solution.status,
        solution.iterations,
        solution.solve_time,
        solution.active_set_size,
        z,
        slack,
    )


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


def stack_others(others: Sequence[ArrayLike] | FloatArray, Np: int) -> FloatArray:
    """Stack the nominal positions of the other vehicles into shape (n_o, Np, 3) (an array
    of that shape is returned as it is)."""
    if len(others) == 0:
        return np.zeros((0, Np, 3))
    arr = np.asarray(others, dtype=float)
    if arr.shape != (len(others), Np, 3):
        raise ValueError(f"others: expected a sequence of ({Np}, 3) arrays, got shape {arr.shape}")
    return arr


def checked_shape(name: str, value: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
    """Return ``value`` as a float array of the given shape, or raise ValueError.

    A float64 array of the right shape is returned as it is (no copy: this runs several
    times per solve). Finiteness is checked later, once, in the compiled kernels, so a NaN
    input is still rejected with a ValueError.
    """
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == shape:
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
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == buffer.shape:
        buffer[...] = value
    else:
        buffer[...] = checked_shape(name, value, buffer.shape)
    return buffer


#: Outcomes of :func:`_outer_prediction`.
NOT_FINITE, BLOCKS_FILLED, WHOLE_QP = 0, 1, 2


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
    collision: FloatArray,
    columns: NDArray[np.int64],
    values: FloatArray,
    cum_jac: FloatArray,
    gamma: FloatArray,
    free: FloatArray,
    error: FloatArray,
    row_weight: FloatArray,
    fill: int,
    index: NDArray[np.int64],
    row_data: FloatArray,
    R_flat: FloatArray,
    H_flat: FloatArray,
    f_flat: FloatArray,
    lower_flat: FloatArray,
    upper_flat: FloatArray,
) -> tuple[int, int]:
    """Prediction (19)-(23), cost terms of (30), collision rows and, with ``fill``, the blocks.

    ``previous`` is the previous plan (row m = y(k+m|k-1)); ``plan_use`` bit 0 says that
    there is one, bit 1 that J_m is evaluated along it (PAPER_NOTES "Outer loop"; else at
    eta(k) throughout). ``cum_jac`` ((Np + 1) * 5, 5) and ``gamma`` (Np * 5, n_z) are
    stacked by sample. ``collision`` is ``[enabled, r_d, threshold, midpoint]``; the rows
    of :func:`collision_rows` against ``others`` (n_o, Np, 3), linearised around the
    previous plan shifted (or the free response before the first plan), go to ``A_ca``
    and ``lower_ca`` (capacity n_o Np). Returns the outcome (:data:`NOT_FINITE`,
    :data:`BLOCKS_FILLED` when :func:`auvdmpc.mpc.blocks.fill_blocks` wrote the blocks,
    :data:`WHOLE_QP` otherwise) and the number of collision rows.
    """
    Np = free.shape[0]
    n_z = columns.shape[0]
    use_plan = plan_use & 2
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
    for i in range(error.shape[0]):
        if not np.isfinite(error[i]):
            return NOT_FINITE, 0
        for c in range(n_z):
            if not np.isfinite(gamma[i, c]):
                return NOT_FINITE, 0
    n_ca = 0
    if collision[0] != 0.0 and others.shape[0] > 0:
        own = np.empty((Np, 3))
        for l in range(Np):
            for c in range(3):
                if plan_use & 1:
                    own[l, c] = previous[min(l + 1, Np - 1), c]
                else:
                    own[l, c] = free[l, c]
        n_ca = _collision_kernel(
            own, others, free, gamma3, collision[1], collision[2], collision[3] != 0.0, A_ca,
            lower_ca,
        )  # fmt: skip
    if fill and fill_blocks(
        gamma, row_weight, error, v_prev, index, row_data, R_flat, H_flat, f_flat, lower_flat,
        upper_flat,
    ):  # fmt: skip
        return BLOCKS_FILLED, n_ca
    return WHOLE_QP, n_ca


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
    :func:`clip_move` does (the applied move always satisfies the bounds), ``output_plan``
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
    for p in range(n_u):
        inc_lo = previous[p] + increment_lower[p]
        inc_hi = previous[p] + increment_upper[p]
        v = min(max(input_plan[0, p], max(lower[p], inc_lo)), min(upper[p], inc_hi))
        input_plan[0, p] = min(max(v, inc_lo), inc_hi)


@njit(cache=True)
def fill_soft_block(
    H_t: FloatArray,
    f_t: FloatArray,
    A_t: FloatArray,
    upper_t: FloatArray,
    lower_t: FloatArray,
    A_ca: FloatArray,
    lower_ca: FloatArray,
    cols: NDArray[np.int64],
    slack_weight: float,
    penalty: float,
    H: FloatArray,
    f: FloatArray,
    A: FloatArray,
    bupper: FloatArray,
    blower: FloatArray,
) -> None:
    """The translation block (n variables, m bound rows) plus the slack s >= 0 and the r
    soft collision rows ``A_ca[:, cols] z + s >= lower_ca`` (26)-(28), in DAQP's layout:
    bounds of the n + 1 variables, then of the m + r rows."""
    n = f_t.shape[0]
    m = A_t.shape[0]
    r = A_ca.shape[0]
    for i in range(n):
        for j in range(n):
            H[i, j] = H_t[i, j]
        H[i, n] = 0.0
        H[n, i] = 0.0
        f[i] = f_t[i]
        bupper[i] = upper_t[i]
        blower[i] = lower_t[i]
    H[n, n] = slack_weight
    f[n] = penalty
    bupper[n] = np.inf
    blower[n] = 0.0
    for j in range(m):
        for i in range(n):
            A[j, i] = A_t[j, i]
        A[j, n] = 0.0
        bupper[n + 1 + j] = upper_t[n + j]
        blower[n + 1 + j] = lower_t[n + j]
    for j in range(r):
        for i in range(n):
            A[m + j, i] = A_ca[j, cols[i]]
        A[m + j, n] = 1.0
        bupper[n + 1 + m + j] = np.inf
        blower[n + 1 + m + j] = lower_ca[j]


FillArguments = tuple[
    int,
    NDArray[np.int64],
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
]


def fill_arguments(layout: BlockLayout | None) -> FillArguments:
    """The trailing arguments of the prediction kernels: fill flag and the layout's arrays.

    Without a layout the kernels get a zero flag and empty arrays (never read).
    """
    if layout is None:
        empty = np.zeros(0)
        return 0, np.zeros(0, dtype=np.int64), np.zeros((3, 0)), empty, empty, empty, empty, empty
    return (
        1,
        layout.index,
        layout.row_data,
        layout.R_flat,
        layout.H_flat,
        layout.f_flat,
        layout.lower_flat,
        layout.upper_flat,
    )


class OuterLoop(ControllerViews):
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

    def __init__(self, settings: OuterLoopSettings, solver: QPSolver) -> None:
        check_loop_arguments(settings, OuterLoopSettings, solver)
        self.settings = settings
        self._solver = solver
        s = settings
        Np = s.Np
        structure = structure_of(s, (s.u_min, s.u_max))
        self._basis, self._bounds = structure.basis, structure.bounds
        self._R, self._shift = structure.R, structure.shift
        self._terms = TrackingTerms(Np, np.array(s.Q_f), np.array(s.Q_n))
        self._du_min = np.array(s.du_min)
        self._du_max = np.array(s.du_max)
        self._u_min = np.array(s.u_min)
        self._u_max = np.array(s.u_max)
        n_z = self._basis.n_parameters
        self._zero5 = np.zeros(5)
        # Work arrays of the compiled kernels, reused every period.
        self._eta = np.empty(5)
        self._v_prev = np.empty(5)
        self._cum_jac2 = np.empty(((Np + 1) * 5, 5))
        self._cum_jac = self._cum_jac2.reshape(Np + 1, 5, 5)
        self._gamma2 = np.empty((Np * 5, n_z))
        self._gamma = self._gamma2.reshape(Np, 5, n_z)
        self._free = np.empty((Np, 5))
        self._work = np.empty((Np * 5, n_z))
        self._row_weight = np.empty(Np * 5)
        self._error = np.empty(Np * 5)
        self._no_rows = SoftRows(np.zeros((0, n_z)), np.zeros(0), 0.0, 1.0)
        col = s.collision
        midpoint = col.form == "midpoint"
        threshold = 0.5 * col.r_s + col.margin if midpoint else col.r_s
        self._collision = np.array([float(col.enabled), col.r_d, threshold, float(midpoint)])
        # Collision rows of the last solve (capacity grows with the number of others).
        self._ca_A = np.empty((0, n_z))
        self._ca_lower = np.empty(0)
        self._layout: BlockLayout | None = None
        self._blocks: BlockSolver | None = None
        self._soft: DaqpWorkspace | None = None
        if isinstance(solver, DaqpSolver) and structure.layout is not None:
            # J of eq. (3): (u, v, w) drive (x, y, z) only, (q, r) drive (theta, psi) only.
            self._layout = structure.layout.with_own_buffers()
            if self._layout is not None:
                self._blocks = BlockSolver(self._layout, solver)
        self._fill_args = fill_arguments(self._layout)
        # What solve() reads every period, bound once.
        self._Np = Np
        self._jacobian_along_plan = s.jacobian == "plan"
        self._collision_on = col.enabled
        self._prediction_args: tuple[Any, ...] = (
            settings.Ts, self._collision, self._basis.input_of_column, self._basis.values,
            self._cum_jac2, self._gamma2, self._free, self._error, self._row_weight,
            *self._fill_args,
        )  # fmt: skip
        self._plan_args: tuple[Any, ...] = (
            self._basis.cumulative, self._free, self._gamma2, self._du_min, self._du_max,
            self._u_min, self._u_max,
        )  # fmt: skip
        if self._layout is not None:
            self._translation = self._layout.views(0)
            n_t = self._translation[1].shape[0]
            # the translation block with the collision slack (see _soft_block)
            self._soft_H = np.zeros((n_t + 1, n_t + 1))
            self._soft_f = np.zeros(n_t + 1)
            self._soft_A = np.zeros((0, n_t + 1))
            self._soft_upper = np.zeros(0)
            self._soft_lower = np.zeros(0)
        self._last_problem: QpProblem | None = None
        self._last_inputs: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self.reset()

    def reset(self) -> None:
        """Forget the previous plan (the next solve uses the frozen J and no warm start)."""
        self._prev_y_plan: FloatArray | None = None
        self._prev_v_plan: FloatArray | None = None
        self._prev_z: FloatArray | None = None
        self._plan_from_qp = False
        self._fallbacks = 0
        self._last_problem = None
        self._last_inputs = None
        if self._blocks is not None:
            self._blocks.reset()
        self._soft = None

    def solve(
        self,
        eta: ArrayLike,
        v_prev: ArrayLike,
        y_f: ArrayLike | None,
        neighbours: Sequence[Neighbour] = (),
        others: Sequence[ArrayLike] | FloatArray = (),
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
            and others.dtype == np.float64
            else stack_others(others, Np)
        )
        previous = self._prev_y_plan
        plan_use = 0
        if previous is not None:
            plan_use = 1 + 2 * (self._jacobian_along_plan and self._plan_from_qp)
        else:
            previous = self._free
        capacity = others_arr.shape[0] * Np if self._collision_on else 0
        if self._ca_A.shape[0] < capacity:
            self._ca_A = np.empty((capacity, self._basis.n_parameters))
            self._ca_lower = np.empty(capacity)
        outcome, n_ca = _outer_prediction(
            eta, v_prev, weighted, weight, previous, plan_use, others_arr, self._ca_A,
            self._ca_lower, *self._prediction_args,
        )  # fmt: skip
        if outcome == NOT_FINITE:
            raise ValueError("eta, v_prev, y_f, neighbours: expected finite values")
        A_ca = self._ca_A[:n_ca]
        lower = self._ca_lower[:n_ca]
        self._last_problem = None
        self._last_inputs = (v_prev, A_ca, lower)
        if outcome == BLOCKS_FILLED:
            ok, status, iterations, solve_time, active, z, slack = self._solve_blocks(A_ca, lower)
        else:
            ok, status, iterations, solve_time, active, z, slack = self._solve_whole(
                v_prev, A_ca, lower
            )
        if ok:
            v_plan = np.empty((Np, 5))
            y_plan = np.empty((Np, 5))
            plans_from_decision(z, v_prev, v_plan, y_plan, *self._plan_args)
            self._prev_z = z
            self._plan_from_qp = True
            fallback = False
        else:
            v_plan, y_plan = self._fallback_plan(eta, v_prev)
            slack = 0.0
            self._prev_z = None
            self._plan_from_qp = False
            self._fallbacks += 1
            fallback = True
        self._prev_v_plan = v_plan
        self._prev_y_plan = y_plan
        stats = SolveStats(status, iterations, solve_time, active, slack, fallback)
        return OuterResult(v_plan[0].copy(), v_plan, y_plan, stats, A_ca.shape[0])

    def _soft_rows(self, A_ca: FloatArray, lower: FloatArray) -> SoftRows:
        col = self.settings.collision
        if A_ca.shape[0] == 0:
            return self._no_rows
        return SoftRows(A_ca, lower, col.penalty, col.slack_weight)

    def _full_problem(
        self, v_prev: FloatArray, A_ca: FloatArray, lower: FloatArray
    ) -> tuple[QpProblem, tuple[int, ...]]:
        """The whole QP (32) of the current buffers, with the collision slack if any."""
        n_z = self._basis.n_parameters
        H = np.empty((n_z, n_z))
        f = np.empty(n_z)
        weighted_gram(self._gamma2, self._row_weight, self._error, self._R, self._work, H, f)
        bl, bu = self._bounds.row_bounds(v_prev)
        return soft_problem(
            H,
            f,
            self._bounds.z_lower,
            self._bounds.z_upper,
            self._bounds.A,
            bl,
            bu,
            (self._soft_rows(A_ca, lower),),
        )

    def _warm_start(self) -> FloatArray | None:
        """The shifted previous decision (the candidate of Section 3.5), or None."""
        return None if self._prev_z is None else self._shift @ self._prev_z

    def _solve_whole(
        self, v_prev: FloatArray, A_ca: FloatArray, lower: FloatArray
    ) -> tuple[bool, str, int, float, int, FloatArray, float]:
        """Solve the whole QP with the controller's backend."""
        n_z = self._basis.n_parameters
        problem, slack_index = self._full_problem(v_prev, A_ca, lower)
        self._last_problem = problem
        return solve_decision(self._solver, problem, self._warm_start(), n_z, slack_index[0])

    def _soft_block(self, A_ca: FloatArray, lower: FloatArray) -> DaqpWorkspace:
        """The translation block with the collision rows and their slack (26)-(28).

        Same construction as :func:`auvdmpc.mpc.qp.soft_problem` on the block: the slack is
        the last variable, the soft rows follow the bound rows. The arrays are views of
        buffers sized for the most rows seen; a new DAQP model is set up only when the
        number of collision rows changes.
        """
        assert self._layout is not None
        col = self.settings.collision
        H_t, f_t, A_t, upper_t, lower_t = self._translation
        n, m, r = f_t.shape[0], A_t.shape[0], A_ca.shape[0]
        ws = self._soft
        if ws is None or ws.shape != (n + 1, m + r):
            if self._soft_A.shape[0] < m + r:
                self._soft_A = np.zeros((m + r, n + 1))
                self._soft_upper = np.zeros(n + 1 + m + r)
                self._soft_lower = np.zeros(n + 1 + m + r)
            solver = self._solver
            assert isinstance(solver, DaqpSolver)
            ws = self._soft = solver.workspace(
                self._soft_H, self._soft_f, self._soft_A[: m + r],
                self._soft_upper[: n + 1 + m + r], self._soft_lower[: n + 1 + m + r],
            )  # fmt: skip
        fill_soft_block(
            H_t, f_t, A_t, upper_t, lower_t, A_ca, lower, self._layout.cols[0],
            col.slack_weight, col.penalty, ws.H, ws.f, ws.A, ws.bupper, ws.blower,
        )  # fmt: skip
        return ws

    def _solve_blocks(
        self, A_ca: FloatArray, lower: FloatArray
    ) -> tuple[bool, str, int, float, int, FloatArray, float]:
        """Solve the translation and rotation blocks (:class:`auvdmpc.mpc.blocks.BlockSolver`).

        With collision rows the translation block carries them and their slack
        (:meth:`_soft_block`).
        """
        assert self._blocks is not None
        soft = self._soft_block(A_ca, lower) if A_ca.shape[0] else None
        z = np.empty(self._basis.n_parameters)
        ok, status, iterations, solve_time, active, first = self._blocks.solve(
            z, self._warm_start, soft
        )
        slack = 0.0
        if ok and first is not None:
            slack = max(float(first[self._layout.cols[0].size]), 0.0)  # type: ignore[union-attr]
        return ok, status, iterations, solve_time, active, z, slack

    def _clip(self, value: FloatArray, v_prev: FloatArray) -> FloatArray:
        return clip_move(value, v_prev, self._du_min, self._du_max, self._u_min, self._u_max)

    def _fallback_plan(self, eta: FloatArray, v_prev: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Shifted previous plan (v(k) = previous v_plan[1]), else v(k-1) held; clipped.

        The predicted outputs follow the fallback velocities through this period's
        prediction model, ``y(k+l) = eta + sum_{m<l} Ts J_m v(k+m)``.
        """
        Np = self.settings.Np
        if self._prev_v_plan is not None:
            v_plan = np.empty((Np, 5))
            v_plan[:-1] = self._prev_v_plan[1:]
            v_plan[-1] = self._prev_v_plan[-1]
        else:
            v_plan = np.tile(v_prev, (Np, 1))
        v_plan[0] = self._clip(v_plan[0], v_prev)
        step_jac = np.diff(self._cum_jac, axis=0)
        y_plan = eta + np.cumsum(np.einsum("mij,mj->mi", step_jac, v_plan), axis=0)
        return v_plan, y_plan
