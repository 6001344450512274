"""Laguerre functions (eqs. 43-47) against their z-transform definition and (44)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from auvdmpc.mpc.laguerre import (
    laguerre_basis,
    laguerre_block_basis,
    laguerre_network,
    laguerre_shift_matrix,
)


def test_network_matches_eq_45() -> None:
    a, M = 0.6, 4
    Xi, L0 = laguerre_network(a, M)
    beta = 1 - a * a
    expected = np.array(
        [
            [a, 0, 0, 0],
            [beta, a, 0, 0],
            [-a * beta, beta, a, 0],
            [a * a * beta, -a * beta, beta, a],
        ]
    )
    np.testing.assert_allclose(Xi, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(L0, np.sqrt(beta) * np.array([1, -a, a * a, -(a**3)]), atol=1e-15)


@pytest.mark.parametrize(("a", "M"), [(0.0, 3), (0.3, 5), (0.7, 3), (0.9, 4)])
def test_basis_is_the_inverse_z_transform_of_eq_43(a: float, M: int) -> None:
    """l_m(k) is the impulse response of X_m(z) one step ahead (X_m has a z^-1 factor)."""
    N = 40
    basis = laguerre_basis(a, M, N)
    impulse = np.zeros(N + 1)
    impulse[0] = 1.0
    for m in range(1, M + 1):
        # X_m(z) = sqrt(beta) z^-1 (z^-1 - a)^(m-1) / (1 - a z^-1)^m, coefficients of z^-n
        num = np.sqrt(1 - a * a) * np.convolve([0.0, 1.0], _poly_power([-a, 1.0], m - 1))
        den = _poly_power([1.0, -a], m)
        response = lfilter(num, den, impulse)
        np.testing.assert_allclose(basis[:, m - 1], response[1:], rtol=0, atol=1e-12)


def _poly_power(poly: list[float], n: int) -> np.ndarray:
    out = np.array([1.0])
    for _ in range(n):
        out = np.convolve(out, poly)
    return out


@pytest.mark.parametrize("a", [0.0, 0.5, 0.7, 0.85])
def test_time_domain_orthonormality(a: float) -> None:
    """(44) in the time domain: sum_k l_m(k) l_n(k) = delta_mn over a long horizon."""
    basis = laguerre_basis(a, 5, 600)
    np.testing.assert_allclose(basis.T @ basis, np.eye(5), rtol=0, atol=1e-10)


@pytest.mark.parametrize("a", [0.2, 0.7])
def test_frequency_domain_orthonormality(a: float) -> None:
    """(44) by quadrature of X_m(e^jw) X_n(e^jw)^* over [-pi, pi] (periodic trapezoid)."""
    M = 4
    w = np.linspace(-np.pi, np.pi, 4096, endpoint=False)
    z = np.exp(1j * w)
    X = np.array(
        [np.sqrt(1 - a * a) / (z - a) * ((1 - a * z) / (z - a)) ** (m - 1) for m in range(1, M + 1)]
    )
    gram = (X @ X.conj().T) / w.size  # (1 / 2 pi) * integral, uniform periodic grid
    np.testing.assert_allclose(gram, np.eye(M), rtol=0, atol=1e-10)


def test_zero_pole_gives_impulses() -> None:
    np.testing.assert_array_equal(laguerre_basis(0.0, 3, 6), np.eye(6, 3))


def test_block_basis_layout() -> None:
    a = np.array([0.1, 0.5, 0.0, 0.7, 0.3])
    M = [1, 2, 3, 2, 1]
    N = 7
    block = laguerre_block_basis(a, M, N)
    assert block.shape == (N * 5, sum(M))
    col = 0
    for p in range(5):
        own = laguerre_basis(a[p], M[p], N)
        np.testing.assert_array_equal(block[p::5, col : col + M[p]], own)
        others = np.delete(np.arange(5), p)
        for q in others:
            assert not np.any(block[q::5, col : col + M[p]])
        col += M[p]


def test_shift_matrix_represents_the_shifted_sequence() -> None:
    a = [0.7, 0.2, 0.0, 0.5, 0.9]
    M = [3, 3, 2, 4, 1]
    N = 12
    block = laguerre_block_basis(a, M, N)
    K = np.random.default_rng(3).standard_normal(sum(M))
    shifted = (block @ K).reshape(N, 5)[1:]
    np.testing.assert_allclose(
        (block @ (laguerre_shift_matrix(a, M) @ K)).reshape(N, 5)[:-1], shifted, atol=1e-13
    )


@pytest.mark.parametrize(
    ("a", "M"), [(1.0, 3), (-0.1, 3), (np.nan, 3), (0.5, 0), (0.5, 2.5), (0.5, True)]
)
def test_invalid_arguments_raise(a: float, M: object) -> None:
    with pytest.raises(ValueError, match=r"a|M"):
        laguerre_network(a, M)  # type: ignore[arg-type]


def test_block_arguments_must_agree() -> None:
    with pytest.raises(ValueError, match="M"):
        laguerre_block_basis([0.5, 0.5], [3], 5)
    with pytest.raises(ValueError, match="N"):
        laguerre_basis(0.5, 3, 0)
