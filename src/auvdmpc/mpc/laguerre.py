"""Discrete Laguerre functions, eqs. (43)-(47) of Zhang et al. (2023).

The m-th discrete Laguerre function is the inverse z-transform of

    X_m(z) = sqrt(1 - a^2) / (z - a) * ((1 - a z) / (z - a))^(m - 1),      (43)

with pole ``0 <= a < 1``. The vector ``L(k) = [l_1(k), ..., l_M(k)]`` obeys the
difference equation ``L(k + 1) = Xi L(k)`` (45) with

    Xi[i, i] = a,   Xi[i, j] = (-a)^(i - j - 1) beta  (i > j),   beta = 1 - a^2,
    L(0) = sqrt(beta) [1, -a, a^2, ..., (-a)^(M - 1)].

The functions are orthonormal, ``sum_k l_m(k) l_n(k) = delta_mn`` (44), and for
``a = 0`` they reduce to unit impulses ``l_m(k) = delta_{k, m-1}``. An input increment
sequence is then ``du(k + l) = L(l)^T K`` (46); for several inputs each input ``p`` has its
own pole ``a_p`` and order ``M_p`` and the stacked parameter vector is
``K = [K^1; ...; K^n_u]`` (47).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def _check_pole(name: str, a: float) -> float:
    value = float(a)
    if not np.isfinite(value) or not 0.0 <= value < 1.0:
        raise ValueError(f"{name}: expected a Laguerre pole with 0 <= a < 1, got {a!r}")
    return value


def _check_order(name: str, M: object) -> int:
    if isinstance(M, bool) or not isinstance(M, int | np.integer) or int(M) < 1:
        raise ValueError(f"{name}: expected an integer number of Laguerre terms >= 1, got {M!r}")
    return int(M)


def _check_horizon(N: object) -> int:
    if isinstance(N, bool) or not isinstance(N, int | np.integer) or int(N) < 1:
        raise ValueError(f"N: expected an integer horizon >= 1, got {N!r}")
    return int(N)


def laguerre_network(a: float, M: int) -> tuple[FloatArray, FloatArray]:
    """Return the Laguerre network ``(Xi, L(0))`` of eq. (45).

    Parameters
    ----------
    a : float
        Pole (scaling factor), ``0 <= a < 1``.
    M : int
        Number of Laguerre terms, ``M >= 1``.

    Returns
    -------
    Xi : ndarray, shape (M, M)
        Lower-triangular transition matrix: ``a`` on the diagonal and
        ``(-a)^(i - j - 1) (1 - a^2)`` below it.
    L0 : ndarray, shape (M,)
        Initial condition ``sqrt(1 - a^2) [1, -a, a^2, ..., (-a)^(M-1)]``.
    """
    a = _check_pole("a", a)
    M = _check_order("M", M)
    beta = 1.0 - a * a
    i, j = np.indices((M, M))
    below = i > j
    # (-a)^0 = 1 also for a = 0, so a = 0 gives the pure shift matrix (impulses).
    exponent = np.where(below, i - j - 1, 0)
    Xi = np.where(below, np.power(-a, exponent) * beta, 0.0)
    Xi[np.diag_indices(M)] = a
    L0 = np.sqrt(beta) * np.power(-a, np.arange(M))
    return Xi, L0


def laguerre_basis(a: float, M: int, N: int) -> FloatArray:
    """Return the Laguerre functions sampled over ``N`` steps, eqs. (45)-(46).

    Parameters
    ----------
    a : float
        Pole, ``0 <= a < 1``.
    M : int
        Number of terms, ``M >= 1``.
    N : int
        Number of samples ``k = 0 .. N-1``.

    Returns
    -------
    ndarray, shape (N, M)
        Row ``k`` is ``L(k)^T``, so ``du(k) = basis[k] @ K`` (46).
    """
    Xi, L0 = laguerre_network(a, M)
    N = _check_horizon(N)
    out = np.empty((N, M))
    out[0] = L0
    # Construction-time recursion (45); M and N are small and this runs once.
    for k in range(1, N):
        out[k] = Xi @ out[k - 1]
    return out


def _check_block_args(a: ArrayLike, M: Sequence[int] | ArrayLike) -> tuple[FloatArray, list[int]]:
    poles = np.asarray(a, dtype=float)
    if poles.ndim != 1 or poles.size < 1:
        raise ValueError(
            f"a: expected a 1-D array of poles (one per input), got shape {poles.shape}"
        )
    orders_raw = list(np.asarray(M).tolist()) if not isinstance(M, list | tuple) else list(M)
    if len(orders_raw) != poles.size:
        raise ValueError(
            f"M: expected {poles.size} orders (one per input, like a), got {len(orders_raw)}"
        )
    for p, value in enumerate(poles):
        _check_pole(f"a[{p}]", value)
    orders = [_check_order(f"M[{p}]", m) for p, m in enumerate(orders_raw)]
    return poles, orders


def laguerre_block_basis(a: ArrayLike, M: Sequence[int] | ArrayLike, N: int) -> FloatArray:
    """Return the MIMO Laguerre map of eq. (47) from ``K`` to stacked increments.

    Parameters
    ----------
    a : array_like, shape (n_u,)
        Pole ``a_p`` of each input.
    M : sequence of int, shape (n_u,)
        Number of terms ``M_p`` of each input.
    N : int
        Number of time samples.

    Returns
    -------
    ndarray, shape (N * n_u, sum(M))
        ``[du(k); du(k+1); ...; du(k+N-1)] = basis @ K`` with
        ``K = [K^1; ...; K^n_u]``: row ``l n_u + p`` holds ``L^p(l)^T`` in the columns of
        ``K^p`` and zeros elsewhere (``bar L(l)^T`` of (47), stacked over ``l``).
    """
    poles, orders = _check_block_args(a, M)
    N = _check_horizon(N)
    n_u = poles.size
    out = np.zeros((N * n_u, sum(orders)))
    col = 0
    for p in range(n_u):
        out[p::n_u, col : col + orders[p]] = laguerre_basis(float(poles[p]), orders[p], N)
        col += orders[p]
    return out


def laguerre_shift_matrix(a: ArrayLike, M: Sequence[int] | ArrayLike) -> FloatArray:
    """Return ``S`` with ``bar L(l + 1)^T K = bar L(l)^T (S K)`` for every ``l``.

    By (45) ``L(l + 1)^T K = L(l)^T Xi^T K``, so the increment sequence of ``K``
    shifted by one step is represented exactly by ``blockdiag(Xi_p^T) K``. This is the
    shifted feasible candidate of the stability proof (Section 3.5), used as a warm start.

    Parameters
    ----------
    a : array_like, shape (n_u,)
        Poles.
    M : sequence of int, shape (n_u,)
        Orders.

    Returns
    -------
    ndarray, shape (sum(M), sum(M))
        Block-diagonal matrix of the transposed networks.
    """
    poles, orders = _check_block_args(a, M)
    size = sum(orders)
    out = np.zeros((size, size))
    col = 0
    for p, m in enumerate(orders):
        Xi, _ = laguerre_network(float(poles[p]), m)
        out[col : col + m, col : col + m] = Xi.T
        col += m
    return out
