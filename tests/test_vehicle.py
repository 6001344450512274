"""Properties of the 5-DOF model matrices of eqs. (1)-(3) (auvdmpc.vehicle.model)."""

from __future__ import annotations

import numpy as np
import pytest

from auvdmpc.vehicle import (
    coriolis_matrix,
    damping_matrix,
    inertia_matrix,
    kinematics_matrix,
    remus100,
    restoring_forces,
    torpedo,
)
from auvdmpc.vehicle.model import FORM_M2C, FORM_OMEGA, acceleration

RNG_SEED = 20231897


def _random_nu(rng: np.random.Generator, n: int) -> np.ndarray:
    scale = np.array([2.0, 1.0, 1.0, 0.3, 0.5])
    return rng.uniform(-1.0, 1.0, size=(n, 5)) * scale


@pytest.mark.parametrize("munk", [False, True])
@pytest.mark.parametrize("form", [FORM_OMEGA, FORM_M2C])
@pytest.mark.parametrize("make", [torpedo, remus100])
def test_coriolis_is_skew_and_does_no_work(make, form, munk):
    p = make().with_changes(munk_moment=munk).packed()
    rng = np.random.default_rng(RNG_SEED)
    for nu in _random_nu(rng, 50):
        c = coriolis_matrix(p, nu, form)
        np.testing.assert_allclose(c, -c.T, atol=1e-12)
        assert abs(nu @ c @ nu) <= 1e-10 * (1.0 + np.abs(c).max() * (nu @ nu))


@pytest.mark.parametrize("munk", [False, True])
def test_coriolis_forms_give_the_same_force(munk):
    p = torpedo().with_changes(munk_moment=munk).packed()
    rng = np.random.default_rng(RNG_SEED + 1)
    for nu in _random_nu(rng, 50):
        np.testing.assert_allclose(
            coriolis_matrix(p, nu, FORM_OMEGA) @ nu,
            coriolis_matrix(p, nu, FORM_M2C) @ nu,
            atol=1e-10,
        )


def test_coriolis_without_munk_is_the_rigid_body_translation_terms():
    # docs/decisions.md "Vehicle": surge m(v r - w q)... on the right-hand side, so
    # C nu = m [q w - r v, r u, -q u, 0, 0].
    params = torpedo()
    p = params.packed()
    m = params.mass
    u, v, w, q, r = 1.2, -0.3, 0.4, 0.05, -0.1
    nu = np.array([u, v, w, q, r])
    expected = m * np.array([q * w - r * v, r * u, -q * u, 0.0, 0.0])
    np.testing.assert_allclose(coriolis_matrix(p, nu, FORM_OMEGA) @ nu, expected, rtol=1e-12)


@pytest.mark.parametrize("make", [torpedo, remus100])
def test_damping_is_positive_definite(make):
    p = make().packed()
    rng = np.random.default_rng(RNG_SEED + 2)
    for nu in _random_nu(rng, 50):
        d = damping_matrix(p, nu)
        sym = 0.5 * (d + d.T)
        assert np.linalg.eigvalsh(sym).min() > 0.0
        assert nu @ d @ nu > 0.0


@pytest.mark.parametrize("munk", [False, True])
@pytest.mark.parametrize("make", [torpedo, remus100])
def test_acceleration_solves_eq_2(make, munk):
    p = make().with_changes(munk_moment=munk).packed()
    rng = np.random.default_rng(RNG_SEED + 3)
    for nu in _random_nu(rng, 20):
        eta = np.array([1.0, -2.0, 3.0, rng.uniform(-0.5, 0.5), rng.uniform(-3, 3)])
        force = rng.normal(size=5) * np.array([100, 100, 100, 5, 5])
        lhs = force - (coriolis_matrix(p, nu, FORM_OMEGA) + damping_matrix(p, nu)) @ nu
        lhs -= restoring_forces(p, eta)
        expected = np.linalg.solve(inertia_matrix(p), lhs)
        np.testing.assert_allclose(acceleration(p, eta, nu, force), expected, rtol=1e-12)


def _rotation_zyx(theta: float, psi: float) -> np.ndarray:
    """R = Rz(psi) Ry(theta) (Fossen's zyx convention, phi = 0), built from elementary turns."""
    rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    ry = np.array(
        [[np.cos(theta), 0, np.sin(theta)], [0, 1, 0], [-np.sin(theta), 0, np.cos(theta)]]
    )
    return rz @ ry


def test_kinematics_inverse_and_rotation_block():
    rng = np.random.default_rng(RNG_SEED + 4)
    for _ in range(50):
        theta = rng.uniform(-1.4, 1.4)
        psi = rng.uniform(-2 * np.pi, 2 * np.pi)
        eta = np.array([5.0, -1.0, 2.0, theta, psi])
        jac = kinematics_matrix(eta)
        rot = _rotation_zyx(theta, psi)
        np.testing.assert_allclose(jac[:3, :3], rot, atol=1e-14)
        j_inv = np.linalg.inv(jac)
        np.testing.assert_allclose(j_inv @ jac, np.eye(5), atol=1e-10)
        # The translational block of J^{-1} is R^T (R orthonormal), the angular one diag(1, cos).
        np.testing.assert_allclose(j_inv[:3, :3], rot.T, atol=1e-10)
        np.testing.assert_allclose(j_inv[3:, 3:], np.diag([1.0, np.cos(theta)]), atol=1e-12)
        np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)


def test_kinematics_heave_sign_is_ned():
    # docs/decisions.md "Vehicle": z_dot = -sin(theta) u + cos(theta) w (nose up climbs).
    theta = 0.3
    jac = kinematics_matrix(np.array([0.0, 0.0, 0.0, theta, 0.7]))
    nu = np.array([1.0, 0.0, 0.0, 0.0, 0.0])
    assert (jac @ nu)[2] == pytest.approx(-np.sin(theta))


def test_restoring_forces_zero_for_neutral_torpedo_and_restoring_for_remus():
    eta = np.array([0.0, 0.0, 0.0, 0.2, 0.0])
    np.testing.assert_array_equal(restoring_forces(torpedo().packed(), eta), np.zeros(5))
    g = restoring_forces(remus100().packed(), eta)
    # Pitch up gives a positive restoring term (opposes theta, since M q_dot = ... - g).
    assert g[3] > 0
    assert restoring_forces(remus100().packed(), -eta)[3] == pytest.approx(-g[3])
