"""The terms of the formation cost (30) and the collision-avoidance rows (26)-(28), shared
by the outer loop and the single loop (scheme c)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvdmpc.mpc.core import FLOAT64, checked_shape
from auvdmpc.mpc.settings import CollisionSettings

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
    the vehicle's own angle (docs/decisions.md "Reference and formation": angle errors are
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
            if not (type(y_j) is np.ndarray and y_j.dtype is FLOAT64 and y_j.shape == (Np, 5)):
                y_j = checked_shape(f"neighbours[{j}].y_j", y_j, (Np, 5))
            if not (type(r_ij) is np.ndarray and r_ij.dtype is FLOAT64 and r_ij.shape == (5,)):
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
    position_margin: float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """Linearised collision-avoidance rows ``A z >= lower`` of eqs. (26)-(28).

    Xi_i holds every vehicle whose nominal trajectory comes within ``r_d`` of this
    vehicle's nominal at some horizon sample, and a row is imposed at each such sample
    (docs/decisions.md "Outer loop"). With ``n = (pbar_i - pbar_j) / ||pbar_i - pbar_j||``
    (S = diag(1, 1, 1, 0, 0): positions only) the row is

    * ``'midpoint'``: ``n^T (p_i(k+l) - (pbar_i + pbar_j) / 2) >= r_s / 2 + margin``;
    * ``'paper'`` (27): ``n^T (p_i(k+l) - pbar_j) >= r_s``,

    with ``p_i(k+l) = free[l-1, :3] + gamma[l-1, :3] @ z``; ``position_margin`` [m] is added
    to the right-hand side (the vehicle's own position uncertainty, docs/navigation.md).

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
    threshold += position_margin
    count = _collision_kernel(own, others, free, gamma, settings.r_d, threshold, midpoint, A, lower)
    return A[:count], lower[:count]


def stack_others(others: Sequence[ArrayLike] | FloatArray, Np: int) -> FloatArray:
    """Stack the nominal positions of the other vehicles into shape (n_o, Np, 3) (an array
    of that shape is returned as it is)."""
    if len(others) == 0:
        return np.zeros((0, Np, 3))
    arr = np.asarray(others, dtype=float)
    if arr.shape != (len(others), Np, 3):
        raise ValueError(f"others: expected a sequence of ({Np}, 3) arrays, got shape {arr.shape}")
    return arr
