"""Condensed predictions (eqs. 21-23, 37, 48-49) against step-by-step simulation."""

from __future__ import annotations

import numpy as np
import pytest

from auvdmpc.mpc.prediction import (
    IncrementBasis,
    increment_constraints,
    integrator_chain_prediction,
    laguerre_increment_basis,
    lti_prediction,
    move_blocking_basis,
    single_loop_prediction,
    velocity_force_model,
)
from auvdmpc.vehicle.model import kinematics_matrix

RNG = np.random.default_rng(20231897)


def _bases(Np: int, Nc: int) -> list[IncrementBasis]:
    return [
        move_blocking_basis(5, Np, Nc),
        laguerre_increment_basis([0.7, 0.5, 0.0, 0.3, 0.9], [3, 2, 4, 1, 3], Np),
    ]


@pytest.mark.parametrize("basis", _bases(20, 8), ids=["blocking", "laguerre"])
def test_integrator_chain_matches_simulation(basis: IncrementBasis) -> None:
    """(19)-(23) with J along a nominal trajectory: eta += Ts J_l v, v += du."""
    Np, Ts = 20, 0.5
    nominal = RNG.uniform(-1.2, 1.2, (Np, 5))
    eta, v_prev = RNG.standard_normal(5), RNG.standard_normal(5)
    z = RNG.standard_normal(basis.n_parameters)
    du = basis.increments(z)
    pose, v = eta.copy(), v_prev.copy()
    expected = np.empty((Np, 5))
    for l in range(Np):
        v = v + du[l]
        pose = pose + Ts * kinematics_matrix(nominal[l]) @ v
        expected[l] = pose
    pred = integrator_chain_prediction(nominal, Ts, basis)
    np.testing.assert_allclose(pred.outputs(np.r_[eta, v_prev], z), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("basis", _bases(10, 5), ids=["blocking", "laguerre"])
def test_lti_prediction_matches_simulation(basis: IncrementBasis) -> None:
    """(35)-(37): x(k+1) = A x + B du + D, y = C x, constant A."""
    A = RNG.standard_normal((10, 10))
    A *= 0.95 / np.max(np.abs(np.linalg.eigvals(A)))
    B = RNG.standard_normal((10, 5))
    C = RNG.standard_normal((5, 10))
    D = RNG.standard_normal(10)
    x0 = RNG.standard_normal(10)
    z = RNG.standard_normal(basis.n_parameters)
    du = basis.increments(z)
    x = x0.copy()
    expected = np.empty((10, 5))
    for l in range(10):
        x = A @ x + B @ du[l] + D
        expected[l] = C @ x
    pred = lti_prediction(A, B, C, D, basis)
    np.testing.assert_allclose(pred.outputs(x0, z), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("basis", _bases(20, 8), ids=["blocking", "laguerre"])
def test_single_loop_prediction_matches_simulation(basis: IncrementBasis) -> None:
    """Scheme (c): eta += Ts J_l nu, nu = Ad nu + Bd tau, tau += du."""
    Np, Ts = 20, 0.5
    Ad = np.eye(5) + 0.05 * RNG.standard_normal((5, 5))
    Bd = np.diag(RNG.uniform(1e-3, 6e-3, 5))
    nominal = RNG.uniform(-1.0, 1.0, (Np, 5))
    eta, nu, tau = RNG.standard_normal(5), RNG.standard_normal(5), 10 * RNG.standard_normal(5)
    z = RNG.standard_normal(basis.n_parameters)
    du = basis.increments(z)
    x0 = np.r_[eta, nu, tau]
    expected = np.empty((Np, 10))
    for l in range(Np):
        eta = eta + Ts * kinematics_matrix(nominal[l]) @ nu
        tau = tau + du[l]
        nu = Ad @ nu + Bd @ tau
        expected[l] = np.r_[eta, nu]
    pred = single_loop_prediction(nominal, Ts, Ad, Bd, basis)
    np.testing.assert_allclose(pred.outputs(x0, z), expected, rtol=0, atol=1e-12)


def test_paper_matrices_for_frozen_jacobian() -> None:
    """With J frozen, Phi and Gamma are H_ix and H_iu of (23) built from A^l and A^l B."""
    Np, Nc, Ts = 6, 3, 0.5
    eta = np.array([1.0, 2.0, 3.0, 0.1, 0.8])
    J = kinematics_matrix(eta)
    A = np.block([[np.eye(5), Ts * J], [np.zeros((5, 5)), np.eye(5)]])
    B = np.vstack([Ts * J, np.eye(5)])
    C = np.hstack([np.eye(5), np.zeros((5, 5))])
    H_ix = np.vstack([C @ np.linalg.matrix_power(A, l) for l in range(1, Np + 1)])
    H_iu = np.zeros((5 * Np, 5 * Nc))
    for l in range(1, Np + 1):
        for j in range(min(l, Nc)):
            H_iu[5 * (l - 1) : 5 * l, 5 * j : 5 * (j + 1)] = (
                C @ np.linalg.matrix_power(A, l - 1 - j) @ B
            )
    pred = integrator_chain_prediction(np.tile(eta, (Np, 1)), Ts, move_blocking_basis(5, Np, Nc))
    np.testing.assert_allclose(pred.Phi, H_ix, atol=1e-13)
    np.testing.assert_allclose(pred.Gamma, H_iu, atol=1e-13)


def test_move_blocking_increments_stop_after_nc() -> None:
    basis = move_blocking_basis(5, 10, 4)
    z = np.arange(20.0) + 1
    du = basis.increments(z)
    np.testing.assert_array_equal(du[:4].ravel(), z)
    assert not np.any(du[4:])
    np.testing.assert_array_equal(
        basis.cumulative, np.cumsum(basis.matrix.reshape(10, 5, 20), 0).reshape(50, 20)
    )


def test_increment_constraints_standard_form() -> None:
    """(29): increments as simple bounds, cumulative rows v(k-1) + sum du in [u_min, u_max]."""
    basis = move_blocking_basis(5, 20, 8)
    lo, hi = -np.arange(1.0, 6.0), np.arange(1.0, 6.0)
    cons = increment_constraints(basis, None, -0.1 * hi, 0.1 * hi, lo, hi)
    assert cons.A.shape == (40, 40)  # samples past Nc - 1 repeat v(k+Nc-1) and are merged
    np.testing.assert_array_equal(cons.z_upper, np.tile(0.1 * hi, 8))
    prev = RNG.standard_normal(5)
    bl, bu = cons.row_bounds(prev)
    np.testing.assert_allclose(bl, np.tile(lo - prev, 8))
    np.testing.assert_allclose(bu, np.tile(hi - prev, 8))


def test_increment_constraints_laguerre_rows() -> None:
    """(50)-(51): rows L(i)^T K and sum_{j<=i} L(j)^T K at every sample; a = 0 drops zeros."""
    Np = 10
    basis = laguerre_increment_basis([0.7] * 5, [3] * 5, Np)
    cons = increment_constraints(
        basis, None, -np.ones(5), np.ones(5), -2 * np.ones(5), 2 * np.ones(5)
    )
    assert cons.A.shape == (2 * 5 * Np, 15)
    assert np.all(np.isinf(cons.z_lower))
    impulses = laguerre_increment_basis([0.0] * 5, [3] * 5, Np)
    cons0 = increment_constraints(
        impulses, (0, 4, 9), -np.ones(5), np.ones(5), -2 * np.ones(5), 2 * np.ones(5)
    )
    # increments exist only at samples 0..2; sample 0 rows (du and cumulative) plus the
    # cumulative rows at 4 (sum of all three) and none new at 9 (same row as at 4)
    assert cons0.A.shape == (5 + 5 + 5, 15)


def test_velocity_force_model_blocks() -> None:
    Ad, Bd = RNG.standard_normal((5, 5)), RNG.standard_normal((5, 5))
    A, B = velocity_force_model(Ad, Bd)
    np.testing.assert_array_equal(A, np.block([[Ad, Bd], [np.zeros((5, 5)), np.eye(5)]]))
    np.testing.assert_array_equal(B, np.vstack([Bd, np.eye(5)]))


def test_shape_errors() -> None:
    basis = move_blocking_basis(5, 4, 2)
    with pytest.raises(ValueError, match="nominal"):
        integrator_chain_prediction(np.zeros((3, 5)), 0.5, basis)
    with pytest.raises(ValueError, match="Nc"):
        move_blocking_basis(5, 4, 5)
    with pytest.raises(ValueError, match="A, B, D"):
        lti_prediction(np.eye(3), np.eye(3, 4), np.eye(2, 3), np.zeros(3), basis)
