"""Disturbance observers: FTESO (7), linear ESO (67), FTESO (68).

References used here are independent of the observers: the nominal plant integrated with
scipy's DOP853, the error dynamics (8) integrated with DOP853, the closed-form error of the
linear ESO (67), and the definition of sig^p.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from numba import njit
from scipy.integrate import solve_ivp

from auvdmpc.observers import (
    FTESO,
    FTESO68,
    MAX_OBSERVER_STEP,
    OBSERVERS,
    LinearESO,
    ObserverGains,
    make_observer,
    sig,
    sig_scalar,
)
from auvdmpc.observers.base import sig_powers
from auvdmpc.vehicle import remus100, torpedo
from auvdmpc.vehicle.model import (
    acceleration,
    coriolis_matrix,
    damping_matrix,
    kinematics_matrix,
    restoring_forces,
)

DT = 0.01  # plant step of the paper scenario (docs/decisions.md "Observers": 100 Hz)
TAU_HELD = np.array([100.0, 20.0, 20.0, 1.0, 1.0])  # accelerates the vehicle to u ~ 0.7 m/s
AMPLITUDE = np.array([10.0, 10.0, 10.0, 5.0, 5.0])  # smooth disturbance, N and N m


def simulate_nominal_plant(
    tau: np.ndarray, disturbance: Callable[[float], np.ndarray], duration: float, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Nominal torpedo plant with an injected tau_d (no model error), DOP853 at rtol 1e-11.

    Returns the sample times t_k = k dt (k = 0..n), eta, nu and the integral of nu there.
    """
    p = torpedo().packed()

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        eta, nu = x[:5], x[5:10]
        nu_dot = acceleration(p, eta, nu, tau + disturbance(t))
        return np.concatenate([kinematics_matrix(eta) @ nu, nu_dot, nu])

    n = round(duration / dt)
    t = np.arange(n + 1) * dt
    sol = solve_ivp(
        rhs, (0.0, t[-1]), np.zeros(15), method="DOP853", rtol=1e-11, atol=1e-11, t_eval=t
    )
    assert sol.success
    return t, sol.y[:5].T, sol.y[5:10].T, sol.y[10:].T


def run_in_periods(
    observer, eta: np.ndarray, nu: np.ndarray, tau: np.ndarray, dt: float
) -> np.ndarray:
    """Feed the observer like the simulator: blocks of 50 plant steps with tau held."""
    observer.reset(eta[0], nu[0])
    n = nu.shape[0] - 1
    out = np.empty((n, 5))
    for j in range(0, n, 50):
        stop = min(j + 50, n)
        observer.run(nu[j:stop], tau, dt, eta_seq=eta[j:stop], out=out[j:stop])
    return out


@pytest.fixture(scope="module")
def sine_run() -> dict[float, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Plant trajectories with tau_d = AMPLITUDE sin(omega t), for omega = 0.25 and 0.5 rad/s."""
    runs = {}
    for omega in (0.25, 0.5):
        t, eta, nu, _ = simulate_nominal_plant(
            TAU_HELD, lambda s, w=omega: AMPLITUDE * np.sin(w * s), 8.0, DT
        )
        runs[omega] = (t, eta, nu, AMPLITUDE * np.sin(omega * t[:, None]))
    return runs


# -- sig^p ----------------------------------------------------------------------------------
@pytest.mark.parametrize("p", [0.0, 0.25, 0.5, 0.75, 1.0, 1.5, -0.5])
def test_sig_exact_at_zero_odd_and_matches_definition(p: float) -> None:
    x = np.array([-3.0, -1e-12, -0.2, 0.0, -0.0, 0.2, 1e-12, 3.0])
    y = sig(x, p)
    assert y[3] == 0.0 and y[4] == 0.0
    assert sig_scalar(0.0, p) == 0.0
    np.testing.assert_array_equal(sig(-x, p), -y)
    nz = x != 0
    np.testing.assert_allclose(y[nz], np.sign(x[nz]) * np.abs(x[nz]) ** p, rtol=1e-15)
    if p == 0.0:
        np.testing.assert_array_equal(y, np.sign(x))


def test_sig_broadcasts_propagates_nan_and_compiles_in_numba() -> None:
    assert sig(np.array([[4.0], [-9.0]]), np.array([0.5, 1.0])).tolist() == [
        [2.0, 4.0],
        [-3.0, -9.0],
    ]
    assert np.isnan(sig(np.nan, 0.5))

    @njit
    def inside_numba(x: np.ndarray) -> np.ndarray:
        return sig(x, 0.25)

    x = np.array([-16.0, 0.0, 81.0])
    np.testing.assert_allclose(inside_numba(x), [-2.0, 0.0, 3.0])


def test_sig_powers_square_roots_equal_the_two_branch_form_and_sig() -> None:
    """The branch-free square-root path of sig_powers: bit for bit the two-branch form
    (sqrt of x or of -x, then the sign), exactly +0 at +-0, NaN for NaN, and within 2 ulp
    of sig^(3/4), sig^(1/2), sig^(1/4) computed with pow."""
    rng = np.random.default_rng(5)
    x = np.concatenate(
        [rng.normal(0, 1, 200), 10.0 ** rng.uniform(-300, 300, 200), [5e-324, 1e308]]
    )
    x = np.concatenate([x, -x])
    for value in x:
        got = sig_powers(value, 0.75, 0.5, 0.25, True)
        half = math.sqrt(abs(value))
        fourth = math.sqrt(half)
        want = (half * fourth, half, fourth) if value > 0 else (-half * fourth, -half, -fourth)
        assert got == want
        for power, g in zip((0.75, 0.5, 0.25), got, strict=True):
            assert g == pytest.approx(sig_scalar(value, power), rel=4.5e-16, abs=0.0)
    for zero in (0.0, -0.0):
        powers = sig_powers(zero, 0.75, 0.5, 0.25, True)
        assert all(v == 0.0 and math.copysign(1.0, v) == 1.0 for v in powers)
    assert all(math.isnan(v) for v in sig_powers(math.nan, 0.75, 0.5, 0.25, True))


# -- validation -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"alpha1": 0.6}, "alpha1"),
        ({"alpha1": 1.0}, "alpha1"),
        ({"alpha1": 2.0 / 3.0}, "alpha1"),
        ({"alpha1": float("nan")}, "alpha1"),
        ({"beta1": (20.0, 20.0, 0.0, 10.0, 10.0)}, "beta1"),
        ({"beta2": (160.0, -1.0, 160.0, 80.0, 80.0)}, "beta2"),
        ({"beta3": (160.0, 160.0, float("nan"), 80.0, 80.0)}, "beta3"),
        ({"beta3": (160.0, 160.0, float("inf"), 80.0, 80.0)}, "beta3"),
        ({"beta1": (20.0, 20.0, 20.0)}, "beta1.*shape"),
        ({"beta2": np.ones((5, 1))}, "beta2.*shape"),
        ({"linear_a1": 0.0}, "linear_a1"),
    ],
)
def test_invalid_gains_raise(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ObserverGains(**kwargs)


def test_factory_validates_and_overrides() -> None:
    with pytest.raises(ValueError, match="kind"):
        make_observer("kalman", torpedo())
    with pytest.raises(ValueError, match="alpha1"):
        make_observer("fteso", torpedo(), alpha1=0.6)
    obs = make_observer("fteso", torpedo(), beta1=[1.0, 2.0, 3.0, 4.0, 5.0])
    assert isinstance(obs, FTESO)
    assert obs.gains.beta1 == (1.0, 2.0, 3.0, 4.0, 5.0)
    assert obs.gains.beta2 == ObserverGains().beta2
    assert isinstance(make_observer("eso", torpedo()), LinearESO)
    assert isinstance(make_observer("fteso68", torpedo()), FTESO68)


@pytest.mark.parametrize("kind", sorted(OBSERVERS))
def test_invalid_steps_and_shapes_raise(kind: str) -> None:
    obs = make_observer(kind, torpedo())
    z = np.zeros(5)
    for dt in (MAX_OBSERVER_STEP * 1.01, 0.05, 0.0, -0.01, float("nan")):
        with pytest.raises(ValueError, match="dt"):
            obs.update(z, z, z, dt)
        with pytest.raises(ValueError, match="dt"):
            obs.run(np.zeros((3, 5)), z, dt)
    obs.update(z, z, z, MAX_OBSERVER_STEP)  # the bound itself is accepted
    with pytest.raises(ValueError, match="nu_seq"):
        obs.run(np.zeros((3, 4)), z, DT)
    with pytest.raises(ValueError, match="nu_seq"):
        obs.run(np.zeros(5), z, DT)
    with pytest.raises(ValueError, match="eta_seq"):
        obs.run(np.zeros((3, 5)), z, DT, eta_seq=np.zeros((2, 5)))
    with pytest.raises(ValueError, match="tau"):
        obs.run(np.zeros((3, 5)), np.zeros(6), DT)
    with pytest.raises(ValueError, match="nu"):
        obs.update(z, np.full(5, np.nan), z, DT)
    with pytest.raises(ValueError, match="out"):
        obs.run(np.zeros((3, 5)), z, DT, out=np.zeros((2, 5)))


def test_pose_required_when_nominal_restoring_forces_do_not_vanish() -> None:
    obs = make_observer("fteso", remus100())  # W != B and CG below CB
    with pytest.raises(ValueError, match="eta_seq"):
        obs.run(np.zeros((3, 5)), np.zeros(5), DT)
    assert obs.run(np.zeros((3, 5)), np.zeros(5), DT, eta_seq=np.zeros((3, 5))).shape == (3, 5)


# -- interface ------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", sorted(OBSERVERS))
def test_run_equals_repeated_update_and_state_is_read_only(kind: str, sine_run) -> None:
    _, eta, nu, _ = sine_run[0.5]
    a = make_observer(kind, torpedo())
    b = make_observer(kind, torpedo())
    a.reset(eta[0], nu[0])
    b.reset(eta[0], nu[0])
    nu_in = nu[:50].copy()
    block = a.run(nu_in, TAU_HELD, DT, eta_seq=eta[:50])
    steps = np.array([b.update(eta[k], nu[k], TAU_HELD, DT) for k in range(50)])
    np.testing.assert_array_equal(block, steps)
    np.testing.assert_array_equal(nu_in, nu[:50])  # input not mutated
    np.testing.assert_array_equal(a.tau_d_hat, block[-1])
    for arr in (a.tau_d_hat, *a.state):
        assert not arr.flags.writeable
    if kind != "fteso":
        np.testing.assert_array_equal(a.state.z3_hat, 0.0)


@pytest.mark.parametrize("kind", sorted(OBSERVERS))
def test_reset_sets_z1_hat_to_z1_and_zero_extended_states(kind: str) -> None:
    obs = make_observer(kind, torpedo())
    obs.run(np.ones((10, 5)), np.ones(5), DT)
    nu0 = np.array([0.5, -0.1, 0.2, 0.01, -0.02])
    obs.reset(np.zeros(5), nu0)
    state = obs.state
    np.testing.assert_array_equal(state.z1_hat, torpedo().inertia_diagonal * nu0)
    np.testing.assert_array_equal(state.z2_hat, 0.0)
    np.testing.assert_array_equal(state.z3_hat, 0.0)


@pytest.mark.parametrize("kind", sorted(OBSERVERS))
def test_first_step_is_the_euler_step_of_z1_dot_equals_g_plus_tau(kind: str) -> None:
    """From reset e1 = 0 and z2_hat = 0, so one step gives z1_hat = z1(0) + dt (G + tau).

    G = nu - C*(nu) nu - D*(nu) nu - g*(eta) of eq. (5), computed here from the model
    matrices; its nu term is the observer's own Euler integral of nu.
    """
    params = remus100()  # g* != 0, so the restoring term is exercised too
    p = params.packed()
    eta = np.array([1.0, 2.0, -3.0, 0.2, 0.5])
    nu = np.array([1.2, -0.1, 0.15, 0.05, -0.08])
    tau = np.array([5.0, -2.0, 3.0, 0.5, -0.4])
    g_term = nu - (coriolis_matrix(p, nu) + damping_matrix(p, nu)) @ nu - restoring_forces(p, eta)
    obs = make_observer(kind, params)
    obs.reset(eta, nu)
    z1_0 = obs.state.z1_hat.copy()
    obs.update(eta, nu, tau, DT)
    np.testing.assert_allclose(obs.state.z1_hat, z1_0 + DT * (g_term + tau), rtol=1e-14, atol=1e-15)
    np.testing.assert_array_equal(obs.tau_d_hat, 0.0)


# -- convergence on a smooth disturbance (nominal plant, no model error) ------------------
@pytest.mark.parametrize(
    ("kind", "omega", "t_converged"),
    [
        # measured: |e2_p| < 1 % of the amplitude of every DOF from 2.4 s (fteso, omega 0.5)
        # and 2.7 s (fteso68, omega 0.25). At omega = 0.5 the second-order FTESO (68) keeps a
        # steady error of about 1.1 % (it has no derivative state), so it is tested at 0.25.
        ("fteso", 0.5, 3.0),
        ("fteso", 0.25, 3.0),
        ("fteso68", 0.25, 3.5),
    ],
)
def test_finite_time_observers_converge_on_smooth_disturbance(
    kind: str, omega: float, t_converged: float, sine_run
) -> None:
    t, eta, nu, tau_d = sine_run[omega]
    est = run_in_periods(make_observer(kind, torpedo()), eta, nu, TAU_HELD, DT)
    rel = np.abs(est - tau_d[1:]) / AMPLITUDE  # row k estimates t_{k+1}
    late = t[1:] >= t_converged
    assert rel[late].max() < 0.01


@pytest.mark.parametrize("omega", [0.25, 0.5])
def test_linear_eso_lag_matches_its_transfer_function(omega: float, sine_run) -> None:
    """(67) cannot reach 1 %: its steady error is the linear response -s(s+l1)/(s^2+l1 s+l2).

    With l1 = 2 beta1, l2 = beta1^2 that is about 2 omega / beta1 of the amplitude (2.5-10 %
    here), so the test checks the whole steady-state error signal, amplitude and phase,
    against the closed form instead.
    """
    t, eta, nu, tau_d = sine_run[omega]
    est = run_in_periods(make_observer("eso", torpedo()), eta, nu, TAU_HELD, DT)
    b = np.asarray(ObserverGains().beta1)
    s = 1j * omega
    h = -s * (s + 2 * b) / (s**2 + 2 * b * s + b**2)
    tk = t[1:, None]
    steady = AMPLITUDE * np.imag(h * np.exp(1j * omega * tk))
    assert np.all(np.abs(h) > 0.02)
    # From 5 s the start-up transient has decayed; what remains besides the lag is the
    # O(dt) forward-Euler bias (dt/2) dG/dt of the moving vehicle (measured: up to 6 % of
    # the lag amplitude at dt = 0.01 s, 1.2 % at 0.002 s).
    late = t[1:] >= 5.0
    deviation = np.abs((est - tau_d[1:])[late] - steady[late]).max(axis=0)
    assert np.all(deviation < 0.08 * np.abs(h) * AMPLITUDE)


# -- error dynamics (8) ---------------------------------------------------------------------
def _sig_ref(x: np.ndarray, p: float) -> np.ndarray:
    return np.sign(x) * np.abs(x) ** p


def test_fteso_discretisation_converges_to_error_dynamics_8_at_first_order() -> None:
    """Observer against the extended system (6): e = z_hat - z versus DOP853 on (8).

    z2 = tau_d(t) = A (cos(w t) + 1/2) is injected into the nominal plant, so z3 = tau_d'
    and sigma = tau_d'' are known in closed form; z1 = M* nu + integral(nu) is taken from
    the plant integration. Forward Euler is first order: halving the step halves the
    deviation from (8).
    """
    amp = np.array([10.0, 8.0, 6.0, 3.0, 2.0])
    w = np.array([0.8, 1.0, 1.2, 0.9, 1.1])
    tau = np.array([100.0, 20.0, -20.0, 1.0, -1.0])

    def z2(t: np.ndarray) -> np.ndarray:
        return amp * (np.cos(w * t) + 0.5)

    def z3(t: np.ndarray) -> np.ndarray:
        return -amp * w * np.sin(w * t)

    gains = ObserverGains()
    b1, b2, b3 = (np.asarray(g) for g in (gains.beta1, gains.beta2, gains.beta3))
    a1, a2, a3 = gains.alpha1, gains.alpha2, gains.alpha3

    def error_rhs(t: float, e: np.ndarray) -> np.ndarray:
        e1, e2, e3 = e[:5], e[5:10], e[10:]
        s1, s2, s3 = _sig_ref(e1, a1), _sig_ref(e1, a2), _sig_ref(e1, a3)
        sigma = -amp * w**2 * np.cos(w * t)
        return np.concatenate(
            [
                -b1 * (s1 + e1) + e2,
                -b2 * (s2 + 2 * s1 + e1) + e3,
                -b3 * (s3 + 2 * s2 + s1) - sigma,
            ]
        )

    duration = 1.5
    e0 = np.concatenate([np.zeros(5), -z2(np.zeros(1)), -z3(np.zeros(1))])
    ref = solve_ivp(
        error_rhs, (0.0, duration), e0, method="DOP853", rtol=1e-10, atol=1e-11, dense_output=True
    )
    assert ref.success
    inertia = torpedo().inertia_diagonal
    deviation = []
    for dt in (0.01, 0.005, 0.0025):
        t, eta, nu, integral = simulate_nominal_plant(
            tau, lambda s: z2(np.asarray(s)), duration, dt
        )
        obs = make_observer("fteso", torpedo())
        obs.reset(eta[0], nu[0])
        errors = np.empty((t.size, 15))
        for k in range(t.size):
            if k > 0:
                obs.update(eta[k - 1], nu[k - 1], tau, dt)
            z1 = inertia * nu[k] + integral[k]
            st = obs.state
            errors[k] = np.concatenate([st.z1_hat - z1, st.z2_hat - z2(t[k]), st.z3_hat - z3(t[k])])
        exact = ref.sol(t).T
        scale = np.abs(exact).reshape(t.size, 3, 5).max(axis=(0, 2))
        dev = np.abs(errors - exact).reshape(t.size, 3, 5).max(axis=(0, 2)) / scale
        deviation.append(dev)
    deviation_arr = np.array(deviation)  # rows: dt; columns: e1, e2, e3 (relative to peak)
    # measured at dt = 0.01: 26 %, 5.8 %, 8.8 % of the peaks of e1, e2, e3
    assert np.all(deviation_arr[0] < [0.35, 0.08, 0.12])
    ratios = deviation_arr[:-1] / deviation_arr[1:]
    assert np.all((ratios > 1.7) & (ratios < 2.6)), ratios


# -- constant disturbance: finite-time versus linear convergence ---------------------------
def _entry_time(t: np.ndarray, err_norm: np.ndarray, radius: float) -> float:
    """First sample time from which err_norm stays <= radius (NaN if it never does)."""
    outside = np.flatnonzero(err_norm > radius)
    if outside.size == 0:
        return float(t[0])
    return float(t[outside[-1] + 1]) if outside[-1] + 1 < t.size else float("nan")


def test_fteso_reaches_small_balls_in_finite_time_faster_than_matched_linear_eso() -> None:
    """Constant tau_d = c, vehicle held at rest by tau = -c (so z1 is constant, nu = 0).

    Matched linear ESO: (67) with the same beta_i1 of Table 1 (both poles at -beta_i1), the
    comparison of Figure 4. Its error has the closed form e2 = -c (1 + beta1 t) exp(-beta1 t)
    (checked), so the time to reach a ball grows by about ln(10) / beta1 per decade of
    radius; the FTESO (7) reaches each ball sooner and the increments shrink (its entry
    times converge to a finite T, measured 0.35, 0.51, 0.59, 0.63 s for 1e-2 .. 1e-5 of
    ||c|| at dt = 1 ms; the linear ESO needs 0.55, 0.81, 1.07, 1.31 s).
    """
    c = np.array([10.0, -10.0, 10.0, 5.0, -5.0])
    dt, duration = 0.001, 2.0
    n = round(duration / dt)
    t = (np.arange(n) + 1) * dt  # row k estimates t_{k+1}
    zeros = np.zeros((n, 5))
    radii = np.linalg.norm(c) * np.array([1e-1, 1e-2, 1e-3, 1e-4, 1e-5])
    entry = {}
    for kind in ("fteso", "eso"):
        obs = make_observer(kind, torpedo())
        obs.reset(np.zeros(5), np.zeros(5))
        e2 = obs.run(zeros, -c, dt) - c
        if kind == "eso":
            b = np.asarray(ObserverGains().beta1)
            closed_form = -c * (1 + b * t[:, None]) * np.exp(-b * t[:, None])
            assert np.abs(e2 - closed_form).max() < 0.003 * np.linalg.norm(c)  # O(dt)
        entry[kind] = np.array([_entry_time(t, np.linalg.norm(e2, axis=1), r) for r in radii])
    assert np.all(np.isfinite(entry["fteso"]))
    assert np.all(entry["fteso"] < 0.8 * entry["eso"])
    steps_fteso = np.diff(entry["fteso"])
    steps_eso = np.diff(entry["eso"])
    assert np.all(np.diff(steps_fteso) < 0)  # shrinking increments: a finite limit
    assert steps_fteso[-1] < 0.25 * steps_eso[-1]
    # exponential: a decade of radius costs at least ln(10) / (slowest pole 10 s^-1)
    assert np.all(steps_eso > np.log(10) / 10.0)


def test_fteso_residual_ball_shrinks_faster_than_first_order_with_the_step() -> None:
    """In discrete time the finite-time terms leave a small limit cycle instead of 0.

    Its radius (measured 0.022 N at dt = 0.01 s, 0.0023 N at 0.005 s for ||c|| = 18.7 N)
    falls roughly with dt^3, far faster than the O(dt) bias of a Lipschitz scheme.
    """
    c = np.array([10.0, -10.0, 10.0, 5.0, -5.0])
    radius = []
    for dt in (0.01, 0.005):
        n = round(4.0 / dt)
        obs = make_observer("fteso", torpedo())
        obs.reset(np.zeros(5), np.zeros(5))
        e2 = obs.run(np.zeros((n, 5)), -c, dt) - c
        radius.append(np.linalg.norm(e2[-round(1.0 / dt) :], axis=1).max())
    assert radius[0] < 0.002 * np.linalg.norm(c)
    assert radius[0] / radius[1] > 6.0
