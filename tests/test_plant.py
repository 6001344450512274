"""The true plant: RK4 accuracy and order, energy, currents, and the exact tau_d of eq. (4)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from auvdmpc.sim.plant import Plant
from auvdmpc.vehicle import (
    VehicleParameters,
    coriolis_matrix,
    damping_matrix,
    inertia_matrix,
    kinematics_matrix,
    restoring_forces,
    torpedo,
)
from auvdmpc.vehicle.model import FORM_OMEGA

NOMINAL = torpedo()
TRUE = NOMINAL.scaled(0.8, 0.8, 0.8)


def _eq65(t: float, nu: np.ndarray) -> np.ndarray:
    amp = np.array([0.1, 0.1, 0.08, 0.02, 0.05])
    sin_amp = np.array([0.2, 0.3, 0.2, 0.1, 0.1])
    freq = np.array([0.1, 0.3, 0.5, 0.3, 0.3])
    return amp * np.sign(nu) + sin_amp * np.sin(freq * t)


def _rotation_partials(theta: float, psi: float) -> tuple[np.ndarray, np.ndarray]:
    """dR/dtheta and dR/dpsi of R = Rz(psi) Ry(theta) (the rotation block of eq. (3))."""
    cps, sps, cth, sth = np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta)
    rz = np.array([[cps, -sps, 0], [sps, cps, 0], [0, 0, 1]])
    drz = np.array([[-sps, -cps, 0], [cps, -sps, 0], [0, 0, 0]])
    ry = np.array([[cth, 0, sth], [0, 1, 0], [-sth, 0, cth]])
    dry = np.array([[-sth, 0, cth], [0, 0, 0], [-cth, 0, -sth]])
    return rz @ dry, drz @ ry


def _reference_rhs(params: VehicleParameters, tau: np.ndarray, gain: float, current=None):
    """(eta, nu)' from the model matrices, written independently of the plant kernel.

    ``current`` is None or a pair of callables t -> v_c^n (3,), t -> vdot_c^n (3,).
    """
    p = params.packed()
    m_inv = np.linalg.inv(inertia_matrix(p))

    def f(t: float, x: np.ndarray) -> np.ndarray:
        eta, nu = x[:5], x[5:]
        jac = kinematics_matrix(eta)
        rot = jac[:3, :3]
        nu_c = np.zeros(5)
        nu_c_dot = np.zeros(5)
        if current is not None:
            vc, vc_dot = current[0](t), current[1](t)
            nu_c[:3] = rot.T @ vc
            # d/dt R(theta, psi) by the chain rule along eq. (3): theta' = q, psi' = r / cos.
            rot_dot = _rotation_partials(eta[3], eta[4])
            rate = rot_dot[0] * nu[3] + rot_dot[1] * nu[4] / np.cos(eta[3])
            nu_c_dot[:3] = rot.T @ vc_dot + rate.T @ vc
        nu_r = nu - nu_c
        force = tau + gain * _eq65(t, nu)
        rhs = force - coriolis_matrix(p, nu_r, FORM_OMEGA) @ nu_r
        rhs -= damping_matrix(p, nu_r) @ nu_r + restoring_forces(p, eta)
        return np.concatenate([jac @ nu, m_inv @ rhs + nu_c_dot])

    return f


def _run(plant: Plant, eta, nu, tau, n_steps, t0=0.0, current=None):
    n = np.asarray(eta).shape[0]
    bufs = [np.empty((n_steps, n, 5)) for _ in range(4)]
    plant.advance(eta, nu, tau, t0, n_steps, current, *bufs)
    return bufs


def _kinetic_energy(params: VehicleParameters, nu: np.ndarray) -> np.ndarray:
    return 0.5 * np.einsum("...i,i,...i->...", nu, params.inertia_diagonal, nu)


@pytest.mark.parametrize("munk", [False, True])
def test_unforced_energy_decays_and_matches_solve_ivp(munk):
    params = TRUE.with_changes(munk_moment=munk)
    plant = Plant(params, NOMINAL, disturbance_gain=0.0, dt=0.01)
    eta0 = np.array([[1.0, 2.0, -3.0, 0.1, 0.4]])
    nu0 = np.array([[1.5, -0.6, 0.4, 0.05, -0.15]])
    zero = np.zeros((1, 5))
    out_eta, out_nu, _, _ = _run(plant, eta0, nu0, zero, 2000)
    energy = _kinetic_energy(params, np.concatenate([nu0, out_nu[:, 0]]))
    assert np.all(np.diff(energy) <= 1e-14 * energy[0])
    assert energy[-1] < 0.01 * energy[0]  # it does decay (damping)
    times = 0.01 * np.arange(1, 2001)
    sol = solve_ivp(
        _reference_rhs(params, zero[0], 0.0),
        (0.0, 20.0),
        np.concatenate([eta0[0], nu0[0]]),
        method="DOP853",
        t_eval=times,
        rtol=1e-10,
        atol=1e-12,
    )
    np.testing.assert_allclose(out_eta[:, 0], sol.y[:5].T, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(out_nu[:, 0], sol.y[5:].T, rtol=1e-6, atol=1e-9)


def test_rk4_converges_at_fourth_order():
    # Constant tau, eq. (65) on; the velocities stay positive, so sign(nu) in eq. (65) and
    # |nu| in D(nu) are smooth along the trajectory and RK4 shows its full order.
    tau = np.array([80.0, 40.0, 30.0, 2.0, 3.0])
    eta0 = np.array([0.0, 0.0, 0.0, 0.05, 0.2])
    nu0 = np.array([1.0, 0.3, 0.2, 0.05, 0.1])
    t_end = 8.0
    sol = solve_ivp(
        _reference_rhs(TRUE, tau, 1.0),
        (0.0, t_end),
        np.concatenate([eta0, nu0]),
        method="DOP853",
        rtol=1e-13,
        atol=1e-13,
        dense_output=True,
    )
    check = sol.sol(np.linspace(0.0, t_end, 400))
    assert check[5:].min() > 0.01  # the premise: no velocity crosses zero
    exact = sol.y[:, -1]
    errors = []
    for dt in (0.2, 0.1, 0.05):
        plant = Plant(TRUE, NOMINAL, disturbance_gain=1.0, dt=dt)
        n = round(t_end / dt)
        out_eta, out_nu, _, _ = _run(plant, eta0[None], nu0[None], tau[None], n)
        final = np.concatenate([out_eta[-1, 0], out_nu[-1, 0]])
        errors.append(np.abs(final - exact).max())
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert errors[-1] < 1e-8
    for ratio in ratios:  # 2^4 = 16 (measured 17.4 and 16.7; 2nd order would give 4)
        assert 14.0 < ratio < 19.0, (errors, ratios)


def test_tau_d_is_quarter_tau_plus_five_quarters_tau_c():
    # docs/decisions.md "Vehicle": with M, C, D x 0.8 and no current, tau_d = 0.25 tau + 1.25 tau_c.
    rng = np.random.default_rng(2)
    n = 6
    eta = np.column_stack(
        [rng.uniform(0, 30, (n, 3)), rng.uniform(-0.17, 0.17, n), rng.uniform(0, np.pi, n)]
    )
    nu = rng.uniform(-0.5, 0.5, (n, 5)) * np.array([2, 1, 1, 0.1, 0.2])
    tau = rng.uniform(-1, 1, (n, 5)) * np.array([200, 300, 300, 5, 8])
    plant = Plant(TRUE, NOMINAL, disturbance_gain=1.0, dt=0.01)
    _, out_nu, tau_d, tau_c = _run(plant, eta, nu, tau, 50, t0=12.3)
    np.testing.assert_allclose(tau_d, 0.25 * tau + 1.25 * tau_c, rtol=1e-12, atol=1e-12)
    # tau_c is eq. (65) at the start of each step, with the velocity at that time.
    nu_start = np.concatenate([nu[None], out_nu[:-1]])
    for k in (0, 17, 49):
        for i in range(n):
            np.testing.assert_allclose(
                tau_c[k, i], _eq65(12.3 + 0.01 * k, nu_start[k, i]), atol=1e-15
            )


def test_tau_d_with_current_and_random_uncertainty_is_eq_4():
    rng = np.random.default_rng(8)
    true = [NOMINAL.perturbed(rng, 0.2) for _ in range(3)]
    plant = Plant(true, NOMINAL, disturbance_gain=1.0, dt=0.01)
    eta = np.array([[0, 0, 0, 0.1, 0.3], [5, 5, -1, -0.1, 2.0], [9, 0, 2, 0.0, -1.0]])
    nu = np.array([[1.0, 0.1, 0.0, 0.02, 0.05], [0.5, 0.0, -0.1, 0.0, -0.1], [0, 0, 0, 0, 0]])
    tau = np.array([[100, 20, 0, 1, 2], [-50, 0, 40, -2, 0], [10, 10, 10, 1, 1]], dtype=float)
    n_steps = 20
    current = 0.1 * np.column_stack(
        [np.cos(0.05 * np.arange(n_steps + 1)), np.ones(n_steps + 1), np.zeros(n_steps + 1)]
    )
    out_eta, out_nu, tau_d, _ = _run(plant, eta, nu, tau, n_steps, t0=3.0, current=current)
    p_nom = NOMINAL.packed()
    m_nom = inertia_matrix(p_nom)
    eta_start = np.concatenate([eta[None], out_eta[:-1]])
    nu_start = np.concatenate([nu[None], out_nu[:-1]])
    for k in (0, 7, 19):
        rate = (current[k + 1] - current[k]) / 0.01
        for i in range(3):
            f = _reference_rhs(
                true[i], tau[i], 1.0, (lambda t, c=current[k]: c, lambda t, r=rate: r)
            )
            x_dot = f(3.0 + 0.01 * k, np.concatenate([eta_start[k, i], nu_start[k, i]]))
            e, v = eta_start[k, i], nu_start[k, i]
            expected = (
                m_nom @ x_dot[5:]
                + coriolis_matrix(p_nom, v, FORM_OMEGA) @ v
                + damping_matrix(p_nom, v) @ v
                + restoring_forces(p_nom, e)
                - tau[i]
            )
            np.testing.assert_allclose(tau_d[k, i], expected, rtol=1e-10, atol=1e-10)


def test_derivative_with_current_matches_the_independent_model():
    plant = Plant(TRUE, NOMINAL, disturbance_gain=1.0)
    eta = np.array([[1.0, 2.0, 3.0, 0.2, -0.7]])
    nu = np.array([[1.1, -0.2, 0.3, 0.04, -0.08]])
    tau = np.array([[30.0, -10.0, 5.0, 1.0, -0.5]])
    vc, vc_dot = np.array([0.3, -0.2, 0.05]), np.array([0.01, 0.02, -0.01])
    eta_dot, nu_dot = plant.derivative(eta, nu, tau, 4.2, vc, vc_dot)
    f = _reference_rhs(TRUE, tau[0], 1.0, (lambda t: vc, lambda t: vc_dot))
    x_dot = f(4.2, np.concatenate([eta[0], nu[0]]))
    np.testing.assert_allclose(eta_dot[0], x_dot[:5], rtol=1e-13)
    np.testing.assert_allclose(nu_dot[0], x_dot[5:], rtol=1e-12)


def test_vehicle_at_rest_in_the_water_drifts_with_the_current_while_turning():
    # nu_r = 0 in translation stays 0 with tau = 0 and g = 0 (nothing acts on the relative
    # motion), so the earth-frame velocity is exactly v_c, whatever the vehicle's yaw rate:
    # this checks R^T v_c and the -S(omega_R) R^T v_c term of d/dt(nu_c), omega_R =
    # (-r tan(theta), q, r); the body rate (0, q, r) fails it at theta != 0.
    plant = Plant(TRUE, NOMINAL, disturbance_gain=0.0, dt=0.01)
    n_steps = 3000
    times = 0.01 * np.arange(n_steps + 1)
    vc = np.column_stack([0.2 + 0.05 * np.sin(0.01 * times), -0.1 + 0 * times, 0.02 + 0 * times])
    eta0 = np.array([[1.0, 2.0, 3.0, 0.1, 0.5]])
    theta, psi = eta0[0, 3], eta0[0, 4]
    rot = kinematics_matrix(eta0[0])[:3, :3]
    nu0 = np.zeros((1, 5))
    nu0[0, :3] = rot.T @ vc[0]
    nu0[0, 4] = 0.5  # spinning in yaw at a pitch; decays through the yaw damping
    out_eta, _, _, _ = _run(plant, eta0, nu0, np.zeros((1, 5)), n_steps, current=vc)
    drift = np.concatenate([[0.0], np.cumsum(0.5 * (vc[1:] + vc[:-1]) * 0.01, axis=0)[:, 0]])
    np.testing.assert_allclose(out_eta[:, 0, 0], eta0[0, 0] + drift[1:], atol=1e-10)
    np.testing.assert_allclose(out_eta[:, 0, 1], eta0[0, 1] - 0.1 * times[1:], atol=1e-10)
    np.testing.assert_allclose(out_eta[:, 0, 2], eta0[0, 2] + 0.02 * times[1:], atol=1e-10)
    assert out_eta[-1, 0, 4] - psi > 0.5  # it did turn
    np.testing.assert_allclose(out_eta[:, 0, 3], theta, atol=1e-14)


def test_advance_is_consistent_and_does_not_mutate():
    plant = Plant(TRUE, NOMINAL, disturbance_gain=1.0)
    eta = np.array([[0.0, 0.0, 0.0, 0.0, 0.0], [10.0, 0.0, -2.0, 0.1, 1.0]])
    nu = np.array([[0.3, 0.0, 0.0, 0.0, 0.0], [0.0, 0.2, 0.0, 0.01, 0.0]])
    tau = np.array([[100.0, 0.0, 0.0, 0.0, 1.0], [0.0, 50.0, -20.0, 1.0, 0.0]])
    copies = [a.copy() for a in (eta, nu, tau)]
    whole = _run(plant, eta, nu, tau, 10, t0=5.0)
    for a, c in zip((eta, nu, tau), copies, strict=True):
        np.testing.assert_array_equal(a, c)
    first = _run(plant, eta, nu, tau, 4, t0=5.0)
    second = _run(plant, first[0][-1], first[1][-1], tau, 6, t0=5.04)
    for w, a, b in zip(whole, first, second, strict=True):
        np.testing.assert_array_equal(w, np.concatenate([a, b]))
    # Per-AUV parameters: each AUV is integrated with its own set.
    other = NOMINAL.scaled(0.9, 0.9, 1.1)
    mixed = _run(Plant([TRUE, other], NOMINAL), eta, nu, tau, 10, t0=5.0)
    alone = _run(Plant(other, NOMINAL), eta[1:], nu[1:], tau[1:], 10, t0=5.0)
    np.testing.assert_array_equal(mixed[0][:, 0], whole[0][:, 0])
    np.testing.assert_array_equal(mixed[0][:, 1], alone[0][:, 0])


def test_invalid_arguments_are_rejected():
    plant = Plant(TRUE, NOMINAL)
    eta = np.zeros((2, 5))
    bufs = [np.empty((3, 2, 5)) for _ in range(4)]
    with pytest.raises(ValueError, match="nu"):
        plant.advance(eta, np.zeros((3, 5)), eta, 0.0, 3, None, *bufs)
    with pytest.raises(ValueError, match="n_steps"):
        plant.advance(eta, eta, eta, 0.0, 0, None, *bufs)
    with pytest.raises(ValueError, match="current"):
        plant.advance(eta, eta, eta, 0.0, 3, np.zeros((3, 3)), *bufs)
    with pytest.raises(ValueError, match="out_tau_d"):
        plant.advance(eta, eta, eta, 0.0, 3, None, bufs[0], bufs[1], np.empty((3, 2, 4)), bufs[3])
    with pytest.raises(ValueError, match="dt"):
        Plant(TRUE, NOMINAL, dt=0.0)
    with pytest.raises(ValueError, match="disturbance_gain"):
        Plant(TRUE, NOMINAL, disturbance_gain=-1.0)
    with pytest.raises(ValueError, match="same length"):
        Plant([TRUE, TRUE], [NOMINAL] * 3)
    with pytest.raises(ValueError, match="eta"):
        Plant([TRUE, TRUE], NOMINAL).advance(np.zeros((3, 5)), eta, eta, 0.0, 3, None, *bufs)


def test_turned_angle_sum_matches_cos_and_sin_to_rounding() -> None:
    """The RK4 stages' cos/sin of theta + d, psi + d by the angle-sum formula (|d| < 1e-3)
    or the library (larger d) agree with numpy's cos/sin of the sum to a few ulp (the
    reference's own sum a + d is rounded: half an ulp of |a| <= 7 is 4.4e-16)."""
    from auvdmpc.sim.plant import _turned

    rng = np.random.default_rng(5)
    angles = rng.uniform(-7.0, 7.0, 200)
    for d in (0.0, 1e-9, -3e-6, 2.5e-4, -9.99e-4, 1e-3, -0.05, 0.7):
        for a in angles:
            c, s = _turned(a, np.cos(a), np.sin(a), d)
            assert abs(c - np.cos(a + d)) <= 1e-15 and abs(s - np.sin(a + d)) <= 1e-15
