"""Exact splitting of a controller's QP into independent blocks, each solved by DAQP.

The QPs of both loops separate exactly; nothing is approximated:

* outer loop (19)-(23): J of eq. (3) maps (u, v, w) only to (x, y, z) and (q, r) only to
  (theta, psi). With diagonal Q_if, Q_ij and R_i1, the Hessian ``Gamma' Q Gamma + R`` of
  (32) is block diagonal in {columns driving u, v, w} and {columns driving q, r}; every
  bound row of (24)-(25) bounds one input, and the collision rows (26)-(28) involve the
  positions only (S = diag(1, 1, 1, 0, 0)).
* inner loop (34)-(42): with C* in the omega form of docs/decisions.md "Vehicle" and no Munk
  moment, C*(nu) couples (u, v, w) among themselves only and M*, D* are diagonal, so the
  Markov parameters ``C A^m B`` of (37) are block diagonal in {X, Y, Z} and {M, N}.

Why it pays: DAQP refactors H every period (H changes with J, C* and D*), and that costs
about ``m n^2`` operations for n variables and m rows. Blocks of 9 and 6 variables with
120 and 80 rows (the outer Laguerre QP of scheme (a)) cost about a third of one QP of 15
variables with 200 rows (measured: 6.4 + 3.5 us of DAQP ``update`` against 15-18 us).

The blocks are found from the structure (which inputs drive which outputs) when a
controller is built; every solve, the compiled :func:`fill_blocks` also checks that the
prediction matrix Gamma has no entry coupling two blocks (exact zeros), and the
controller solves the whole QP whenever one does.

The compiled kernels take few arguments on purpose: numba's dispatcher costs 40-150 ns
per array argument, which matters at the microsecond scale of these solves, so the
integer layout of the blocks is packed into one array (:attr:`BlockLayout.index`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numba import njit
from numpy.typing import NDArray

from auvdmpc.mpc.prediction import IncrementConstraints
from auvdmpc.mpc.qp import RELAXED_OPTIMAL, RELAXED_STATUS, DaqpSolver, DaqpWorkspace

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Inputs (and outputs) of the two blocks of both loops: translation, then rotation.
TRANSLATION_ROTATION: tuple[tuple[int, ...], tuple[int, ...]] = ((0, 1, 2), (3, 4))

#: Sections of :attr:`BlockLayout.index`, in order (the first 9 entries are their starts,
#: the 10th the end): block of each output component, block of each decision column, the
#: columns of every block one block after the other, the start of each block in that list
#: (G + 1 entries), the position in the bound buffers of every bound row, the input each
#: bound row bounds, the start of each block's H in ``H_flat``, the start of each block's
#: bounds in the bound buffers.
(
    SECTION_OUTPUT_GROUP,
    SECTION_COLUMN_GROUP,
    SECTION_COLS,
    SECTION_COLS_START,
    SECTION_ROW_POSITION,
    SECTION_ROW_INPUT,
    SECTION_H_START,
    SECTION_BOUND_START,
    SECTION_A_START,
) = range(9)
_N_SECTIONS = 9


@dataclass(frozen=True, eq=False)
class BlockLayout:
    """How the decision vector and the bound rows of one QP split into blocks.

    Block ``g`` holds the decision columns ``cols[g]`` and the bound rows ``rows[g]``;
    its H, f and bounds live in slices of the flat buffers ``H_flat``, ``f_flat``,
    ``lower_flat``, ``upper_flat`` (written by :func:`fill_blocks`), whose per-block views
    (:meth:`views`) a :class:`~auvdmpc.mpc.qp.DaqpWorkspace` reads in place.
    """

    cols: tuple[IntArray, ...]
    """Decision columns of each block (ascending)."""
    rows: tuple[IntArray, ...]
    """Bound rows (of :class:`~auvdmpc.mpc.prediction.IncrementConstraints`) of each block."""
    index: IntArray
    """The integer layout, packed (sections listed at :data:`SECTION_OUTPUT_GROUP`)."""
    row_data: FloatArray
    """Per bound row, block after block, shape (3, m): 1.0 for an amplitude row (0.0 for an
    increment row), its lower and its upper bound for a previous input of zero."""
    R_flat: FloatArray
    """The decision weight's diagonal blocks, laid out as ``H_flat``."""
    H_flat: FloatArray
    f_flat: FloatArray
    lower_flat: FloatArray
    upper_flat: FloatArray
    A_flat: FloatArray
    """The bound-row matrices of every block (row-major, block after block), constant."""

    @property
    def n_blocks(self) -> int:
        """Number of blocks."""
        return len(self.cols)

    def with_own_buffers(self) -> BlockLayout:
        """The same layout with its own copies of the H, f and bound buffers (the
        variables' simple bounds in them are constant; the constant arrays are shared)."""
        return replace(
            self,
            H_flat=self.H_flat.copy(),
            f_flat=self.f_flat.copy(),
            lower_flat=self.lower_flat.copy(),
            upper_flat=self.upper_flat.copy(),
        )

    def views(self, g: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """(H, f, A, upper, lower) of block g: views of the flat buffers, plus the constant A."""
        n = self.cols[g].size
        m = self.rows[g].size
        h0 = sum(c.size**2 for c in self.cols[:g])
        f0 = sum(c.size for c in self.cols[:g])
        b0 = f0 + sum(r.size for r in self.rows[:g])
        a0 = sum(c.size * r.size for c, r in zip(self.cols[:g], self.rows[:g], strict=True))
        return (
            self.H_flat[h0 : h0 + n * n].reshape(n, n),
            self.f_flat[f0 : f0 + n],
            self.A_flat[a0 : a0 + m * n].reshape(m, n),
            self.upper_flat[b0 : b0 + n + m],
            self.lower_flat[b0 : b0 + n + m],
        )


def block_layout(
    input_of_column: IntArray,
    bounds: IncrementConstraints,
    weight: FloatArray,
    groups: Sequence[Sequence[int]],
    n_outputs: int,
) -> BlockLayout | None:
    """Split a QP by inputs: block g holds the columns driving ``groups[g]``.

    Output component p is predicted by block g when p is in ``groups[g]`` (both loops:
    input p drives output p, eqs. (19) and (35)).

    Parameters
    ----------
    input_of_column : ndarray of int, shape (n_z,)
        Input driven by each decision column (:class:`~auvdmpc.mpc.prediction.IncrementBasis`).
    bounds : IncrementConstraints
        The loop's bound rows (each bounds one input).
    weight : ndarray, shape (n_z, n_z)
        The decision weight (bar R of (32)/(42), or R on K of (52)).
    groups : sequence of sequences of int
        A partition of the inputs (and of the outputs).
    n_outputs : int
        Number of output components n_y (equal to the number of inputs).

    Returns
    -------
    BlockLayout or None
        None when the split cannot be exact: fewer than two non-empty blocks, or a
        weight or bound-row entry coupling two blocks.

    Raises
    ------
    ValueError
        If ``groups`` is not a partition of the inputs, or ``n_outputs`` differs from
        the number of inputs.
    """
    n_inputs = bounds.n_inputs
    if n_outputs != n_inputs:
        raise ValueError(f"n_outputs: expected {n_inputs} (one per input), got {n_outputs}")
    input_group = _partition(groups, n_inputs)
    column_group = input_group[np.asarray(input_of_column, dtype=np.int64)]
    row_group = input_group[bounds.row_input]
    G = len(groups)
    cols = tuple(np.flatnonzero(column_group == g).astype(np.int64) for g in range(G))
    rows = tuple(np.flatnonzero(row_group == g).astype(np.int64) for g in range(G))
    if sum(c.size > 0 for c in cols) < 2 or _coupled(weight, bounds, column_group, rows):
        return None
    return _assemble_layout(bounds, weight, input_group, column_group, cols, rows)


def _coupled(
    weight: FloatArray,
    bounds: IncrementConstraints,
    column_group: IntArray,
    rows: tuple[IntArray, ...],
) -> bool:
    """Whether a weight entry or a bound row couples the columns of two blocks."""
    if np.any(weight[column_group[:, None] != column_group[None, :]] != 0.0):
        return True
    for g, block_rows in enumerate(rows):
        other = np.flatnonzero(column_group != g)
        if np.any(bounds.A[np.ix_(block_rows, other)] != 0.0):
            return True
    return False


def _assemble_layout(
    bounds: IncrementConstraints,
    weight: FloatArray,
    input_group: IntArray,
    column_group: IntArray,
    cols: tuple[IntArray, ...],
    rows: tuple[IntArray, ...],
) -> BlockLayout:
    """The flat arrays of a separable split (:class:`BlockLayout`): the index sections, the
    constant bounds and weight blocks, the bound rows' data."""
    G = len(cols)
    sizes = np.array([c.size for c in cols], dtype=np.int64)
    counts = np.array([r.size for r in rows], dtype=np.int64)
    H_start = np.concatenate([[0], np.cumsum(sizes**2)])[:-1]
    bound_start = np.concatenate([[0], np.cumsum(sizes + counts)])
    row_position = np.concatenate(
        [bound_start[g] + sizes[g] + np.arange(counts[g]) for g in range(G)]
    )
    all_rows = np.concatenate(rows)
    sections = [
        input_group,
        column_group,
        np.concatenate(cols),
        np.concatenate([[0], np.cumsum(sizes)]),
        row_position,
        bounds.row_input[all_rows],
        H_start,
        bound_start[:-1],
        np.concatenate([[0], np.cumsum(sizes * counts)])[:-1],
    ]
    starts = _N_SECTIONS + 1 + np.concatenate([[0], np.cumsum([s.size for s in sections])])
    index = np.concatenate([starts, *sections]).astype(np.int64)
    lower_flat = np.zeros(int(bound_start[-1]))
    upper_flat = np.zeros(int(bound_start[-1]))
    R_flat = np.zeros(int((sizes**2).sum()))
    for g in range(G):
        # constant parts: the simple bounds of the block's columns and its weight block
        b0 = int(bound_start[g])
        lower_flat[b0 : b0 + sizes[g]] = bounds.z_lower[cols[g]]
        upper_flat[b0 : b0 + sizes[g]] = bounds.z_upper[cols[g]]
        h0 = int(H_start[g])
        R_flat[h0 : h0 + sizes[g] ** 2] = weight[np.ix_(cols[g], cols[g])].ravel()
    row_data = np.ascontiguousarray(
        np.vstack(
            [
                bounds.row_cumulative[all_rows].astype(float),
                bounds.base_lower[all_rows],
                bounds.base_upper[all_rows],
            ]
        ).reshape(3, all_rows.size)
    )
    return BlockLayout(
        cols=cols,
        rows=rows,
        index=index,
        row_data=row_data,
        R_flat=R_flat,
        H_flat=np.zeros(int((sizes**2).sum())),
        f_flat=np.zeros(int(sizes.sum())),
        lower_flat=lower_flat,
        upper_flat=upper_flat,
        A_flat=np.concatenate(
            [np.asarray(bounds.A[np.ix_(rows[g], cols[g])], dtype=float).ravel() for g in range(G)]
        ),
    )


def _partition(groups: Sequence[Sequence[int]], size: int) -> IntArray:
    owner = np.full(size, -1, dtype=np.int64)
    for g, members in enumerate(groups):
        for p in members:
            if not 0 <= int(p) < size or owner[int(p)] >= 0:
                owner[:] = -2
                break
            owner[int(p)] = g
    if np.any(owner < 0):
        raise ValueError(
            f"groups: expected a partition of the inputs 0..{size - 1}, got "
            f"{[list(g) for g in groups]}"
        )
    return owner


@njit(cache=True)
def _section(index: IntArray, k: int) -> IntArray:
    return index[index[k] : index[k + 1]]


@njit(cache=True, fastmath={"reassoc", "contract"})
def _weighted_gram(
    columns: FloatArray,
    weighted: FloatArray,
    error: FloatArray,
    R: FloatArray,
    H: FloatArray,
    f: FloatArray,
) -> None:
    """``H = columns' W columns + R`` (flat, exactly symmetric) and ``f = columns' W error``.

    ``columns`` and ``weighted`` (n, rows) hold a block's columns of Gamma without and with
    the row weights W. Dot products of contiguous rows, reassociated so that they
    vectorise: a block has a few dozen rows, where a BLAS call costs more than the sums.
    """
    n, rows = columns.shape
    for a in range(n):
        wa = weighted[a]
        total = 0.0
        for i in range(rows):
            total += wa[i] * error[i]
        f[a] = total
        for b in range(a, n):
            cb = columns[b]
            total = 0.0
            for i in range(rows):
                total += wa[i] * cb[i]
            H[a * n + b] = total + R[a * n + b]
            H[b * n + a] = total + R[b * n + a]


@njit(cache=True)
def fill_blocks(
    gamma: FloatArray,
    row_weight: FloatArray,
    error: FloatArray,
    previous: FloatArray,
    index: IntArray,
    row_data: FloatArray,
    R_flat: FloatArray,
    H_flat: FloatArray,
    f_flat: FloatArray,
    lower_flat: FloatArray,
    upper_flat: FloatArray,
) -> bool:
    """Write every block's H, f and row bounds; return False if Gamma couples two blocks.

    ``gamma`` (n_rows, n_z) is the stacked prediction matrix with output component
    ``rho % n_y`` in row rho, ``row_weight`` and ``error`` the diagonal weights and the
    free-response error of :func:`auvdmpc.mpc.qp.quadratic_cost`: block g gets
    ``H_g = Gamma_g' W Gamma_g + R_g`` and ``f_g = Gamma_g' W error`` over its own rows
    and columns, and the bounds of its rows for the previous input ``previous``
    (:meth:`~auvdmpc.mpc.prediction.IncrementConstraints.row_bounds`). Nothing is written
    when a row of one block's outputs has a non-zero entry in another block's column
    (then the split would not be exact).
    """
    output_group = _section(index, SECTION_OUTPUT_GROUP)
    column_group = _section(index, SECTION_COLUMN_GROUP)
    cols = _section(index, SECTION_COLS)
    cols_start = _section(index, SECTION_COLS_START)
    row_position = _section(index, SECTION_ROW_POSITION)
    row_input = _section(index, SECTION_ROW_INPUT)
    H_start = _section(index, SECTION_H_START)
    n_rows, n_z = gamma.shape
    n_y = output_group.shape[0]
    for rho in range(n_rows):
        g = output_group[rho % n_y]
        for c in range(n_z):
            if column_group[c] != g and gamma[rho, c] != 0.0:
                return False
    n_samples = n_rows // n_y
    for g in range(cols_start.shape[0] - 1):
        start = cols_start[g]
        n = cols_start[g + 1] - start
        outputs = 0
        for r in range(n_y):
            outputs += output_group[r] == g
        # Gather the block's rows (weighted and not) and let BLAS form the Gram matrix.
        # Gather the block's rows column by column (weighted and not).
        block = np.empty((n, n_samples * outputs))
        weighted = np.empty((n, n_samples * outputs))
        block_error = np.empty(n_samples * outputs)
        i = 0
        for rho in range(n_rows):
            if output_group[rho % n_y] != g:
                continue
            w = row_weight[rho]
            for a in range(n):
                value = gamma[rho, cols[start + a]]
                block[a, i] = value
                weighted[a, i] = w * value
            block_error[i] = error[rho]
            i += 1
        h0 = H_start[g]
        _weighted_gram(
            block, weighted, block_error, R_flat[h0 : h0 + n * n], H_flat[h0 : h0 + n * n],
            f_flat[start : start + n],
        )  # fmt: skip
    for j in range(row_position.shape[0]):
        shift = row_data[0, j] * previous[row_input[j]]
        lower_flat[row_position[j]] = row_data[1, j] - shift
        upper_flat[row_position[j]] = row_data[2, j] - shift
    return True


@njit(cache=True)
def solve_unconstrained(
    index: IntArray,
    A_flat: FloatArray,
    H_flat: FloatArray,
    f_flat: FloatArray,
    lower_flat: FloatArray,
    upper_flat: FloatArray,
    tolerance: float,
    first: int,
    z: FloatArray,
    solved: IntArray,
) -> int:
    """Solve blocks ``first..G-1`` whose unconstrained minimiser is feasible; return how many.

    For a strictly convex QP the minimiser of ``1/2 z'Hz + f'z`` without constraints,
    ``z = -H^-1 f`` (Cholesky), is the QP's unique solution whenever it satisfies every
    bound; this is DAQP's own first iteration from an empty working set, done here without
    the update of DAQP's data (its factorisation of ``A H^-1 A'``). Feasibility is checked
    with DAQP's absolute primal tolerance. Block g's solution is written into ``z`` at its
    columns and ``solved[g]`` set to 1; a block with a bound violated, or whose H is not
    numerically positive definite, gets ``solved[g] = 0`` and is left to DAQP.
    """
    cols = _section(index, SECTION_COLS)
    cols_start = _section(index, SECTION_COLS_START)
    H_start = _section(index, SECTION_H_START)
    bound_start = _section(index, SECTION_BOUND_START)
    A_start = _section(index, SECTION_A_START)
    G = cols_start.shape[0] - 1
    count = 0
    for g in range(G):
        solved[g] = 0
    for g in range(first, G):
        start = cols_start[g]
        n = cols_start[g + 1] - start
        h0 = H_start[g]
        b0 = bound_start[g]
        m = (bound_start[g + 1] if g + 1 < G else lower_flat.shape[0]) - b0 - n
        L = np.empty((n, n))
        positive = True
        for i in range(n):
            for j in range(i + 1):
                total = H_flat[h0 + i * n + j]
                for k in range(j):
                    total -= L[i, k] * L[j, k]
                if i == j:
                    if not total > 0.0:
                        positive = False
                        break
                    L[i, i] = np.sqrt(total)
                else:
                    L[i, j] = total / L[j, j]
            if not positive:
                break
        if not positive:
            continue
        x = np.empty(n)
        for i in range(n):  # L y = -f
            total = -f_flat[start + i]
            for k in range(i):
                total -= L[i, k] * x[k]
            x[i] = total / L[i, i]
        for i in range(n - 1, -1, -1):  # L' z = y
            total = x[i]
            for k in range(i + 1, n):
                total -= L[k, i] * x[k]
            x[i] = total / L[i, i]
        feasible = True
        for i in range(n):
            if x[i] < lower_flat[b0 + i] - tolerance or x[i] > upper_flat[b0 + i] + tolerance:
                feasible = False
                break
        a0 = A_start[g]
        for j in range(m):
            if not feasible:
                break
            total = 0.0
            for i in range(n):
                total += A_flat[a0 + j * n + i] * x[i]
            k = b0 + n + j
            if total < lower_flat[k] - tolerance or total > upper_flat[k] + tolerance:
                feasible = False
        if feasible:
            for i in range(n):
                z[cols[start + i]] = x[i]
            solved[g] = 1
            count += 1
    return count


def block_workspaces(layout: BlockLayout, solver: DaqpSolver) -> list[DaqpWorkspace]:
    """One persistent DAQP model per block, over the layout's buffers."""
    return [solver.workspace(*layout.views(g)) for g in range(layout.n_blocks)]


class BlockSolver:
    """Solves the blocks of a :class:`BlockLayout`: the unconstrained check, then DAQP.

    Every block whose unconstrained minimiser is feasible is solved by
    :func:`solve_unconstrained` (one compiled call for all blocks); the others by their
    own persistent DAQP model (warm-started by its previous working set). Reported
    statistics are summed over the blocks: iterations (0 for a block the check solved),
    time in the solver (the wall time of the check plus DAQP's own ``solve_time`` of
    each DAQP block) and active constraints.

    Parameters
    ----------
    layout : BlockLayout
    solver : DaqpSolver
        The controller's backend: its settings (iteration limit, primal tolerance) are
        used for every block.
    """

    def __init__(self, layout: BlockLayout, solver: DaqpSolver) -> None:
        self.layout = layout
        self.workspaces = block_workspaces(layout, solver)
        self._tolerance = float(solver.settings["primal_tol"])
        self._n_blocks = layout.n_blocks
        self._solved = np.zeros(layout.n_blocks, dtype=np.int64)
        #: Whether blocks are first tried with the unconstrained check (False sends every
        #: block to DAQP: the benchmark measures what the check saves that way).
        self.unconstrained_check = True
        #: Blocks solved by the unconstrained check and by DAQP since construction.
        self.unconstrained_solves = 0
        self.daqp_solves = 0
        #: Calls of :meth:`solve` and their total wall time [s] (the time spent in the QP
        #: solver, as seen from the controller: check, DAQP updates and solves).
        self.calls = 0
        self.wall_time = 0.0

    def reset(self) -> None:
        """Drop every DAQP model (no warm start from before)."""
        for ws in self.workspaces:
            ws.invalidate()

    def solve(
        self,
        z: FloatArray,
        warm_start: Callable[[], FloatArray | None],
        first: DaqpWorkspace | None = None,
    ) -> tuple[bool, str, int, float, int, FloatArray | None]:
        """Solve every block into ``z`` (n_z,).

        Parameters
        ----------
        z : ndarray, shape (n_z,)
            Receives the solution at every block's columns.
        warm_start : callable
            Returns a primal guess for the decision vector (n_z,) or None; called only
            when a DAQP model is (re)built.
        first : DaqpWorkspace, optional
            A replacement for block 0 (the outer loop's block with collision rows and a
            slack as extra last variable); it always goes to DAQP.

        Returns
        -------
        ok, status, iterations, solve_time, active
            As :class:`~auvdmpc.mpc.qp.SolveStats` reports them (status of the failing
            block when not ok).
        first_solution
            DAQP's whole solution of the replacement block (with its extra variables), or
            None.
        """
        start = time.perf_counter()
        try:
            return self._solve(z, warm_start, first, start)
        finally:
            self.calls += 1
            self.wall_time += time.perf_counter() - start

    def _solve(
        self,
        z: FloatArray,
        warm_start: Callable[[], FloatArray | None],
        first: DaqpWorkspace | None,
        start: float,
    ) -> tuple[bool, str, int, float, int, FloatArray | None]:
        layout = self.layout
        # the replacement block always goes to DAQP; without the check every block does
        checked_from = 0 if first is None else 1
        if not self.unconstrained_check:
            checked_from = self._n_blocks
        solved = solve_unconstrained(
            layout.index, layout.A_flat, layout.H_flat, layout.f_flat, layout.lower_flat,
            layout.upper_flat, self._tolerance, checked_from, z, self._solved,
        )  # fmt: skip
        solve_time = time.perf_counter() - start
        self.unconstrained_solves += solved
        if solved == self._n_blocks:  # the common case: no bound active anywhere
            return True, "optimal", 0, solve_time, 0, None
        iterations = 0
        active = 0
        first_solution = None
        status = "optimal"
        for g in range(self._n_blocks):
            if self._solved[g]:
                continue
            self.daqp_solves += 1
            ws = first if g == 0 and first is not None else self.workspaces[g]
            cols = layout.cols[g]
            guess = None
            shifted = None if ws.is_set_up else warm_start()
            if shifted is not None:
                guess = np.zeros(ws.shape[0])
                guess[: cols.size] = shifted[cols]
            x, flag, its, seconds, n_active = ws.solve(guess, rows_changed=ws is first)
            if x is None:
                return False, ws.status(flag, its), its, seconds, n_active, None
            iterations += its
            solve_time += seconds
            active += n_active
            z[cols] = x[: cols.size]
            if ws is first:
                first_solution = x
            if flag == RELAXED_OPTIMAL:  # reported as the whole QP's status
                status = RELAXED_STATUS
        return True, status, iterations, solve_time, active, first_solution
