"""Soft rows of the controllers' QPs: one slack per block of rows, exact penalty.

The outer loop's collision rows (26)-(28), the inner loop's terminal rows (Section 3.5)
and the single loop's velocity bounds (24) are soft: a QP gets one slack variable per
non-empty :class:`SoftRows` block (:func:`soft_problem`, :func:`assemble_soft`).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from auvdmpc.mpc.qp import QpProblem

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, eq=False)
class SoftRows:
    """Soft one-sided rows ``A z + s >= lower`` sharing one slack ``s >= 0``.

    The slack costs ``penalty * s + weight * s^2 / 2``: an exact (L1) penalty, plus a
    small quadratic term that keeps the Hessian positive definite. While the hard rows
    are feasible with multipliers summing below ``penalty``, ``s = 0`` at the optimum.
    """

    A: FloatArray
    """Row matrix, shape (r, n)."""
    lower: FloatArray
    """Right-hand sides, shape (r,)."""
    penalty: float
    """Linear penalty per unit of slack."""
    weight: float
    """Quadratic slack weight (> 0)."""


class SoftAssembly(NamedTuple):
    """The arguments of :func:`assemble_soft` (named as its parameters, checked by a test)."""

    H: FloatArray
    f: FloatArray
    lb: FloatArray
    ub: FloatArray
    A: FloatArray
    bl: FloatArray
    bu: FloatArray
    soft_A: FloatArray
    soft_columns: NDArray[np.int64]
    soft_lower: FloatArray
    soft_slack: NDArray[np.int64]
    slack_penalty: FloatArray
    slack_weight: FloatArray
    out_H: FloatArray
    out_f: FloatArray
    out_lb: FloatArray
    out_ub: FloatArray
    out_A: FloatArray
    out_bl: FloatArray
    out_bu: FloatArray


@njit(cache=True)
def assemble_soft(
    H: FloatArray,
    f: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    A: FloatArray,
    bl: FloatArray,
    bu: FloatArray,
    soft_A: FloatArray,
    soft_columns: NDArray[np.int64],
    soft_lower: FloatArray,
    soft_slack: NDArray[np.int64],
    slack_penalty: FloatArray,
    slack_weight: FloatArray,
    out_H: FloatArray,
    out_f: FloatArray,
    out_lb: FloatArray,
    out_ub: FloatArray,
    out_A: FloatArray,
    out_bl: FloatArray,
    out_bu: FloatArray,
) -> None:
    """A QP (n variables, m rows) plus k slacks ``s >= 0`` and the soft rows
    ``soft_A[r, soft_columns] z + s[soft_slack[r]] >= soft_lower[r]``, into ``out_*``.

    The slacks follow the variables, the soft rows follow the hard ones; slack s costs
    ``slack_penalty[s] s + slack_weight[s] s^2 / 2``. ``soft_columns`` maps each of the n
    variables to its column of ``soft_A`` (the outer loop's translation block takes its
    columns of the whole decision's collision rows).
    """
    n = f.shape[0]
    k = slack_penalty.shape[0]
    m = A.shape[0]
    out_H[:, :] = 0.0
    out_H[:n, :n] = H
    out_f[:n] = f
    out_lb[:n] = lb
    out_ub[:n] = ub
    for s in range(k):
        out_H[n + s, n + s] = slack_weight[s]
        out_f[n + s] = slack_penalty[s]
        out_lb[n + s] = 0.0
        out_ub[n + s] = np.inf
    out_A[:, :] = 0.0
    out_A[:m, :n] = A
    out_bl[:m] = bl
    out_bu[:m] = bu
    for r in range(soft_A.shape[0]):
        for i in range(n):
            out_A[m + r, i] = soft_A[r, soft_columns[i]]
        out_A[m + r, n + soft_slack[r]] = 1.0
        out_bl[m + r] = soft_lower[r]
        out_bu[m + r] = np.inf


def soft_problem(
    H: FloatArray,
    f: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    A: FloatArray,
    bl: FloatArray,
    bu: FloatArray,
    soft: tuple[SoftRows, ...],
) -> tuple[QpProblem, tuple[int, ...]]:
    """Append one slack variable per non-empty :class:`SoftRows` block to a QP.

    Returns
    -------
    problem : QpProblem
        Decision vector ``[z; s_1; ...]`` (slacks in the order of the non-empty blocks).
    slack_index : tuple of int
        For each block of ``soft``, the index of its slack in the decision vector, or -1
        when the block has no rows (and no slack was added).
    """
    n = f.shape[0]
    present = [block for block in soft if block.A.shape[0] > 0]
    if not present:
        return QpProblem(H, f, lb, ub, A, bl, bu), tuple(-1 for _ in soft)
    index: list[int] = []
    k = 0
    for block in soft:
        index.append(n + k if block.A.shape[0] > 0 else -1)
        k += block.A.shape[0] > 0
    n_total = n + k
    m_total = A.shape[0] + sum(block.A.shape[0] for block in present)
    if len(present) == 1:
        soft_A, soft_lower = present[0].A, present[0].lower
        soft_slack = np.zeros(soft_A.shape[0], dtype=np.int64)
    else:
        soft_A = np.concatenate([block.A for block in present])
        soft_lower = np.concatenate([block.lower for block in present])
        soft_slack = np.repeat(
            np.arange(k, dtype=np.int64), [block.A.shape[0] for block in present]
        )
    out = QpProblem(
        np.empty((n_total, n_total)),
        np.empty(n_total),
        np.empty(n_total),
        np.empty(n_total),
        np.empty((m_total, n_total)),
        np.empty(m_total),
        np.empty(m_total),
    )
    arguments = SoftAssembly(
        H, f, lb, ub, A, bl, bu, np.ascontiguousarray(soft_A, dtype=float),
        np.arange(n, dtype=np.int64), np.ascontiguousarray(soft_lower, dtype=float),
        soft_slack, np.array([block.penalty for block in present]),
        np.array([block.weight for block in present]), out.H, out.f, out.lb, out.ub, out.A,
        out.bl, out.bu,
    )  # fmt: skip
    assemble_soft(*arguments)
    return out, tuple(index)


def with_worst_slack(
    A: FloatArray, lower: FloatArray, slack_of_row: NDArray[np.int64]
) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """Rows with a slack per neighbour (``slack_of_row``, non-decreasing, at least one row)
    written twice: with their own slacks, then all with one more slack shared by every
    row. Each row then holds up to either slack, so the shared one is the largest
    violation and the exact penalty charges it as well as each neighbour's: the vehicle
    can neither keep clear of one neighbour at no cost while another's rows fail (one
    slack for all rows) nor give one neighbour up to keep clear of two others (one per
    neighbour only; docs/safety.md "When the rows cannot hold")."""
    shared = int(slack_of_row[-1]) + 1
    return (
        np.vstack([A, A]),
        np.concatenate([lower, lower]),
        np.concatenate([slack_of_row, np.full(lower.shape[0], shared, dtype=np.int64)]),
    )


def grouped_rows(
    A: FloatArray,
    lower: FloatArray,
    slack_of_row: NDArray[np.int64],
    penalty: float,
    weight: float,
) -> tuple[SoftRows, ...]:
    """Rows ``A z + s_g >= lower`` as one :class:`SoftRows` block per slack g, rows of a
    slack consecutive (``slack_of_row`` non-decreasing, as the robust rows write it: one
    slack per neighbour, docs/safety.md "When the rows cannot hold")."""
    bounds = [*np.flatnonzero(np.diff(slack_of_row, prepend=-1)).tolist(), lower.shape[0]]
    return tuple(
        SoftRows(A[start:end], lower[start:end], penalty, weight) for start, end in pairwise(bounds)
    )
