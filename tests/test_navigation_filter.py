"""Navigation filter: Jacobian, filterpy reference, linear-Gaussian batch reference, NEES."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter
from scipy.stats import chi2

from auvdmpc.environment import SINE_AMPLITUDE, SINE_FREQUENCY
from auvdmpc.navigation import (
    BOUND_SIGMAS_95,
    DvlSettings,
    FilterSettings,
    FixSettings,
    FleetNavigation,
    NavigationFilter,
    NavigationSettings,
    SensorSuite,
    initial_estimate,
    schedule,
)
from auvdmpc.navigation.filter import (
    CLONE,
    DISTURBANCE,
    N_STATE,
    clone_position,
    continuous_jacobian,
    fleet_nees,
    predict,
    update_scalar,
    wrap_angle,
)
from auvdmpc.navigation.sensors import sample_step
from auvdmpc.sim.plant import Plant
from auvdmpc.vehicle import torpedo
from auvdmpc.vehicle.model import (
    coriolis_matrix,
    damping_matrix,
    inertia_matrix,
    kinematics_matrix,
    restoring_forces,
    scalar_model,
)

DT = 0.01
N_SUB = 50


def _state(rng: np.random.Generator) -> np.ndarray:
    x = np.zeros(N_STATE)
    x[:5] = [3.0, -2.0, -5.0, 0.2, 1.1]
    x[5:10] = [1.2, -0.3, 0.2, 0.05, -0.08]
    x[DISTURBANCE : DISTURBANCE + 5] = rng.normal(0, 5, 5)
    return x


@pytest.mark.parametrize("munk", [False, True])
def test_jacobian_matches_central_differences_of_the_mean(munk: bool) -> None:
    params = torpedo().with_changes(munk_moment=munk, bg_z=0.02, buoyancy=1800.0)
    sm = scalar_model(params.packed())
    rng = np.random.default_rng(1)
    x = _state(rng)
    tau = rng.normal(0, 20, 5)
    A = np.zeros((10, 15))
    continuous_jacobian(sm, x, A)
    qd = np.zeros(N_STATE)
    work_A, G = np.zeros((10, 15)), np.zeros((N_STATE, N_STATE))

    def f(z: np.ndarray) -> np.ndarray:
        out = z.copy()
        predict(sm, out, np.zeros((N_STATE, N_STATE)), tau, DT, qd, work_A, G)
        return out

    h = 1e-6
    for c in range(15):
        e = np.zeros(N_STATE)
        e[c] = h
        col = (f(x + e) - f(x - e)) / (2 * h)
        expected = np.zeros(N_STATE)
        expected[:10] = DT * A[:, c]
        expected[c] += 1.0
        np.testing.assert_allclose(col, expected, atol=1e-8, err_msg=f"column {c}")


def _reference_mean(params, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Forward Euler of eqs. (1)-(2) from the model's matrices (not the filter's scalars)."""
    p = params.packed()
    eta, nu, d = x[:5], x[5:10], x[DISTURBANCE : DISTURBANCE + 5]
    M = inertia_matrix(p)
    force = coriolis_matrix(p, nu) @ nu + damping_matrix(p, nu) @ nu + restoring_forces(p, eta)
    out = x.copy()
    out[:5] = eta + DT * kinematics_matrix(eta) @ nu
    out[5:10] = nu + DT * np.linalg.solve(M, tau + d - force)
    return out


def _truth_period(plant, eta, nu, tau, t0):
    traj_eta = np.empty((N_SUB + 1, *eta.shape))
    traj_nu = np.empty_like(traj_eta)
    traj_eta[0], traj_nu[0] = eta, nu
    buf = np.empty((N_SUB, *eta.shape))
    plant.advance(eta, nu, tau, t0, N_SUB, None, traj_eta[1:], traj_nu[1:], buf, buf.copy())
    return traj_eta, traj_nu


def _tau(k: int, n: int, rng: np.random.Generator) -> np.ndarray:
    t = 0.5 * k
    tau = np.zeros((n, 5))
    phase = np.arange(n)
    tau[:, 0] = 80 + 40 * np.sin(0.05 * t + phase)
    tau[:, 2] = 20 * np.sin(0.07 * t)
    tau[:, 3] = 3 * np.sin(0.13 * t)
    tau[:, 4] = 8 * np.sin(0.1 * t + phase)
    return tau + rng.normal(0, 2, tau.shape)


def _start(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    eta = np.zeros((n, 5))
    eta[:, 0] = 10.0 * np.arange(n)
    eta[:, 2] = -5.0
    eta[:, 4] = rng.uniform(0, 3, n)
    nu = np.zeros((n, 5))
    nu[:, 0] = 1.0
    return eta, nu


def test_filter_equals_filterpy_extended_kalman_filter() -> None:
    """Same inputs through filterpy's EKF give the same estimates and covariances."""
    nominal = torpedo()
    plant = Plant(nominal.scaled(0.8, 0.8, 0.8), nominal, 1.0, DT)
    rng = np.random.default_rng(5)
    suite = SensorSuite(
        dvl=DvlSettings(dropout_probability=0.2),
        fix=FixSettings(latency=0.3, dropout_probability=0.2),
    )
    n_periods = 8
    sched = schedule(suite, 1, n_periods * N_SUB, DT, rng)
    settings = FilterSettings()
    filt = NavigationFilter(nominal, 1, DT, settings)
    eta, nu = _start(1, rng)
    e0, v0 = initial_estimate(eta, nu, settings, rng)
    filt.reset(e0, v0, sched)

    ekf = ExtendedKalmanFilter(dim_x=N_STATE, dim_z=1)
    ekf.x = filt.x[0].copy()
    ekf.P = filt.P[0].copy()
    ekf.Q = np.diag(settings.process_variance(DT))
    sm = scalar_model(nominal.packed())
    tau_held = np.zeros(5)
    ekf.predict_x = lambda u=0: setattr(ekf, "x", _reference_mean(nominal, ekf.x, tau_held))
    A = np.zeros((10, 15))
    out_x = np.empty((N_SUB + 1, 1, 10))
    out_std = np.empty_like(out_x)
    pending: dict[int, list[int]] = {}
    stored: dict[int, float] = {}
    counts = {"delayed": 0}
    for k in range(n_periods):
        tau = _tau(k, 1, rng)
        traj_eta, traj_nu = _truth_period(plant, eta, nu, tau, 0.5 * k)
        filt.run(sched, k * N_SUB, tau, traj_eta, traj_nu, out_x, out_std)
        jump = settings.force_model_uncertainty * (tau[0] - tau_held)
        tau_held[:] = tau[0]
        ekf.P[DISTURBANCE : DISTURBANCE + 5, DISTURBANCE : DISTURBANCE + 5] += np.diag(jump**2)
        for j in range(1, N_SUB + 1):
            g = k * N_SUB + j
            continuous_jacobian(sm, ekf.x, A)
            F = np.eye(N_STATE)
            F[:10, :15] += DT * A
            ekf.F = F
            ekf.predict()
            taken = np.flatnonzero(sched.taken == g)
            truth = np.concatenate([traj_eta[j, 0], traj_nu[j, 0]])
            arriving = list(np.flatnonzero(sched.arrival == g))
            rows = [e for e in arriving if not sched.delayed[e]] + pending.pop(g, [])
            if rows:
                idx = [
                    CLONE + sched.component[e] if sched.delayed[e] else sched.component[e]
                    for e in rows
                ]
                z = np.array([truth[sched.component[e]] + sched.noise[e] for e in rows])
                for r, e in enumerate(rows):
                    if sched.delayed[e]:
                        z[r] = stored[e]
                H = np.zeros((len(rows), N_STATE))
                H[np.arange(len(rows)), idx] = 1.0

                def residual(a, b, rows=rows):
                    y = a - b
                    for r, e in enumerate(rows):
                        if sched.angle[e]:
                            y[r] = wrap_angle(y[r])
                    return y

                ekf.update(
                    z, lambda x, H=H: H, lambda x, H=H: H @ x,
                    R=np.diag(sched.variance[rows]), residual=residual,
                )  # fmt: skip
            delayed_now = [e for e in taken if sched.delayed[e]]
            if delayed_now:
                stored.update({e: truth[sched.component[e]] + sched.noise[e] for e in delayed_now})
                counts["delayed"] += 1
                pending.setdefault(int(sched.arrival[delayed_now[0]]), []).extend(delayed_now)
                clone_position(ekf.x, ekf.P)
            np.testing.assert_allclose(out_x[j, 0], ekf.x[:10], rtol=0, atol=1e-9)
        np.testing.assert_allclose(filt.P[0], ekf.P, rtol=1e-9, atol=1e-12)
        eta, nu = traj_eta[-1].copy(), traj_nu[-1].copy()
    assert counts["delayed"] >= 2  # delayed fixes were taken, cloned and applied
    assert np.count_nonzero(sched.component == 5) < 5 * 4 * 0.95  # DVL samples were dropped


def test_delayed_fix_by_cloning_equals_the_batch_solution_of_a_linear_gaussian_model() -> None:
    """Linear model, delayed fixes, dropped samples: the filter equals batch least squares."""
    rng = np.random.default_rng(3)
    n = 15
    F = np.eye(n) + 0.05 * rng.normal(size=(n, n)) / math.sqrt(n)
    Q = np.diag(rng.uniform(0.01, 0.05, n))
    P0 = np.diag(rng.uniform(0.5, 2.0, n))
    m0 = rng.normal(size=n)
    K = 12
    truth = [m0 + rng.multivariate_normal(np.zeros(n), P0)]
    for _ in range(K):
        truth.append(F @ truth[-1] + rng.multivariate_normal(np.zeros(n), Q))
    # (taken step, arrival step, component, variance): direct samples and delayed fixes
    meas = [(k, k, c, 0.1) for k in range(1, K + 1) for c in (5, 6) if rng.random() > 0.3]
    meas += [(k, k + 2, c, 0.2) for k in (2, 5, 9) for c in (0, 1, 2)]
    meas = [m for m in meas if m[1] <= K]
    z = {id(m): truth[m[0]][m[2]] + rng.normal(0, math.sqrt(m[3])) for m in meas}

    # filter: 18-state with the clone, primitives of auvdmpc.navigation.filter
    x = np.zeros(N_STATE)
    x[:n] = m0
    P = np.zeros((N_STATE, N_STATE))
    P[:n, :n] = P0
    clone_position(x, P)
    Fa = np.eye(N_STATE)
    Fa[:n, :n] = F
    Qa = np.zeros((N_STATE, N_STATE))
    Qa[:n, :n] = Q
    pj = np.zeros((2, N_STATE))
    for k in range(1, K + 1):
        x = Fa @ x
        P = Fa @ P @ Fa.T + Qa
        for m in meas:
            if m[1] == k:
                delayed = m[1] > m[0]
                update_scalar(x, P, CLONE + m[2] if delayed else m[2], z[id(m)], m[3], False, pj)
        if any(m[0] == k and m[1] > m[0] for m in meas):
            clone_position(x, P)

    # batch: information form over every state x_0..x_K
    N = n * (K + 1)
    info = np.zeros((N, N))
    vec = np.zeros(N)
    P0i, Qi = np.linalg.inv(P0), np.linalg.inv(Q)
    info[:n, :n] += P0i
    vec[:n] += P0i @ m0
    for k in range(K):
        a, b = slice(n * k, n * k + n), slice(n * k + n, n * k + 2 * n)
        info[a, a] += F.T @ Qi @ F
        info[a, b] -= F.T @ Qi
        info[b, a] -= Qi @ F
        info[b, b] += Qi
    for m in meas:
        r = n * m[0] + m[2]
        info[r, r] += 1.0 / m[3]
        vec[r] += z[id(m)] / m[3]
    cov = np.linalg.inv(info)
    mean = cov @ vec
    last = slice(n * K, n * K + n)
    np.testing.assert_allclose(x[:n], mean[last], atol=1e-9)
    np.testing.assert_allclose(P[:n, :n], cov[last, last], atol=1e-9)


def _nees_run(
    seed: int, n: int, periods: int, suite: SensorSuite, settings: FilterSettings | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """NEES of [eta, nu] per period end and vehicle on the 80 % plant with eq. (65).

    Also the squared normalised error of each component, (periods, n, 10).
    """
    nominal = torpedo()
    plant = Plant(nominal.scaled(0.8, 0.8, 0.8), nominal, 1.0, DT)
    rng = np.random.default_rng(seed)
    settings = settings or FilterSettings()
    sched = schedule(suite, n, periods * N_SUB, DT, rng)
    filt = NavigationFilter(nominal, n, DT, settings)
    eta, nu = _start(n, rng)
    filt.reset(*initial_estimate(eta, nu, settings, rng), sched)
    out_x = np.empty((N_SUB + 1, n, 10))
    out_std = np.empty_like(out_x)
    nees = np.empty((periods, n))
    z2 = np.empty((periods, n, 10))
    for k in range(periods):
        tau = _tau(k, n, rng)
        traj_eta, traj_nu = _truth_period(plant, eta, nu, tau, 0.5 * k)
        filt.run(sched, k * N_SUB, tau, traj_eta, traj_nu, out_x, out_std)
        eta, nu = traj_eta[-1].copy(), traj_nu[-1].copy()
        err = out_x[-1] - np.concatenate([eta, nu], axis=1)
        err[:, 4] = [wrap_angle(a) for a in err[:, 4]]
        z2[k] = (err / out_std[-1]) ** 2
        for i in range(n):
            nees[k, i] = err[i] @ np.linalg.solve(filt.P[i, :10, :10], err[i])
    return nees, z2


def test_nees_stays_in_its_95_percent_band_averaged_over_seeds() -> None:
    """[eta, nu] (10 dof): the NEES averaged over 4 seeds x 2 AUVs, every period of 120 s.

    A consistent filter's ensemble mean lies in the chi-square(80)/8 band 95 % of the time;
    the defaults (derived from the models, FilterSettings) must keep it there at least 90 %
    of the time, leaving it no more than 5 % on either side. The earlier hand tuning
    (velocity 1e-3, force 0.3, kappa 0.1) was above the band in 13 % of the periods.
    """
    runs = [_nees_run(seed, 2, 240, SensorSuite())[0] for seed in range(4)]
    nees = np.concatenate(runs, axis=1)
    m = nees.shape[1]
    lo, hi = chi2.ppf([0.025, 0.975], 10 * m) / m
    mean = nees.mean(axis=1)
    inside = np.mean((mean >= lo) & (mean <= hi))
    assert inside >= 0.9, f"NEES inside its 95 % band at {inside:.0%} of the periods"
    assert np.mean(mean < lo) <= 0.05, "pessimistic: covariance too large"
    assert np.mean(mean > hi) <= 0.05, "optimistic: covariance too small"
    assert 9.0 <= nees.mean() <= 11.0


def test_default_disturbance_noise_is_that_of_eq65() -> None:
    """The random-walk densities of d cover eq. (65) as the nominal model sees it.

    ``(1 + kappa) a sqrt(w / 2)`` per DOF: over one correlation time 1/w the walk spreads
    as far as the sine's RMS; kappa = 1/0.8 - 1 for the plant at 80 % of the nominal model.
    """
    s = FilterSettings()
    assert s.force_model_uncertainty == pytest.approx(1 / 0.8 - 1)
    q = (1 + s.force_model_uncertainty) * SINE_AMPLITUDE * np.sqrt(SINE_FREQUENCY / 2)
    for density, dofs in ((s.force_noise, slice(0, 3)), (s.moment_noise, slice(3, 5))):
        assert q[dofs].max() <= density <= 1.1 * q[dofs].max()


def test_position_uncertainty_grows_in_a_fix_outage_and_collapses_after() -> None:
    """No fix and no DVL (bottom lock lost) for 40 s: the position std grows, the error
    stays within 3 std, and both shrink once the sensors return."""
    suite = SensorSuite(
        dvl=DvlSettings(outages=((30.0, 70.0),)), fix=FixSettings(outages=((30.0, 70.0),))
    )
    nominal = torpedo()
    plant = Plant(nominal.scaled(0.8, 0.8, 0.8), nominal, 1.0, DT)
    rng = np.random.default_rng(11)
    sched = schedule(suite, 1, 200 * N_SUB, DT, rng)
    lost = (sched.taken >= 3000) & (sched.taken < 7000) & (sched.component < 2)
    assert not np.any(
        lost | ((sched.taken >= 3000) & (sched.taken < 7000) & (sched.component == 5))
    )
    settings = FilterSettings()
    filt = NavigationFilter(nominal, 1, DT, settings)
    eta, nu = _start(1, rng)
    filt.reset(*initial_estimate(eta, nu, settings, rng), sched)
    out_x = np.empty((N_SUB + 1, 1, 10))
    out_std = np.empty_like(out_x)
    std = np.empty(200)
    err = np.empty(200)
    for k in range(200):
        tau = _tau(k, 1, rng)
        traj_eta, traj_nu = _truth_period(plant, eta, nu, tau, 0.5 * k)
        filt.run(sched, k * N_SUB, tau, traj_eta, traj_nu, out_x, out_std)
        eta, nu = traj_eta[-1].copy(), traj_nu[-1].copy()
        std[k] = np.hypot(out_std[-1, 0, 0], out_std[-1, 0, 1])
        err[k] = np.hypot(*(out_x[-1, 0, :2] - eta[0, :2]))
    before, end_outage, after = std[55:59].mean(), std[138], std[150:].mean()
    assert end_outage > 2 * before
    assert after < 1.5 * before
    assert np.all(err[60:140] < 3 * std[60:140] + 0.05)


def test_fleet_nees_equals_the_quadratic_form() -> None:
    rng = np.random.default_rng(2)
    n = 3
    P = np.zeros((n, N_STATE, N_STATE))
    for i in range(n):
        B = rng.normal(size=(N_STATE, N_STATE))
        P[i] = B @ B.T + 0.1 * np.eye(N_STATE)
    x = rng.normal(size=(n, N_STATE))
    eta, nu = rng.normal(size=(n, 5)), rng.normal(size=(n, 5))
    eta[0, 4] = x[0, 4] + 2 * np.pi + 0.1  # the heading error is wrapped
    out = np.empty(n)
    fleet_nees(P, x, eta, nu, out)
    for i in range(n):
        e = x[i, :10] - np.concatenate([eta[i], nu[i]])
        e[4] = wrap_angle(e[4])
        np.testing.assert_allclose(out[i], e @ np.linalg.solve(P[i, :10, :10], e), rtol=1e-10)


def test_fleet_navigation_reports_its_estimate_bound_and_nees() -> None:
    nominal = torpedo()
    plant = Plant(nominal.scaled(0.8, 0.8, 0.8), nominal, 1.0, DT)
    rng = np.random.default_rng(4)
    nav = FleetNavigation(NavigationSettings(), nominal, 2, DT, 10 * N_SUB, rng)
    eta, nu = _start(2, rng)
    nav.start(eta, nu)
    before = nav.eta_hat.copy()
    assert not np.allclose(before, eta)  # the prior mean is a draw around the truth
    var = np.trace(nav.filter.P[0, :3, :3])
    np.testing.assert_allclose(nav.position_bound()[0], BOUND_SIGMAS_95 * math.sqrt(var))
    traj_eta, traj_nu = _truth_period(plant, eta, nu, _tau(0, 2, rng), 0.0)
    est, std = nav.advance(0, _tau(0, 2, rng), traj_eta, traj_nu)
    np.testing.assert_array_equal(est[0, :, :5], before)
    np.testing.assert_array_equal(est[-1, :, :5], nav.eta_hat)
    np.testing.assert_allclose(std[-1], np.sqrt(np.diagonal(nav.filter.P[:, :10, :10], 0, 1, 2)))
    out = np.empty(2)
    fleet_nees(nav.filter.P, nav.filter.x, traj_eta[-1], traj_nu[-1], out)
    np.testing.assert_allclose(nav.nees(), out, rtol=1e-12)
    with pytest.raises(ValueError, match="bound_sigmas"):
        NavigationSettings(bound_sigmas=-1.0)


def test_covariance_on_the_sample_grid_matches_the_plant_rate_filter() -> None:
    """The covariance every 5 plant steps (the sensors' common step) against every step.

    Same inputs (80 % plant, random force steps, 60 s, 2 AUVs): the standard deviations
    agree to 2 % and the estimates to 0.3 of a standard deviation; the plant-rate filter
    is the one checked against filterpy above.
    """
    suite = SensorSuite()
    assert sample_step(suite, DT) == 5
    nominal = torpedo()
    plant = Plant(nominal.scaled(0.8, 0.8, 0.8), nominal, 1.0, DT)
    n, periods = 2, 120
    est, std = {}, {}
    for every in (1, 5):
        rng = np.random.default_rng(7)
        settings = FilterSettings()
        sched = schedule(suite, n, periods * N_SUB, DT, rng)
        filt = NavigationFilter(nominal, n, DT, settings, covariance_every=every)
        eta, nu = _start(n, rng)
        filt.reset(*initial_estimate(eta, nu, settings, rng), sched)
        out_x = np.empty((N_SUB + 1, n, 10))
        out_std = np.empty_like(out_x)
        xs, ss = [], []
        for k in range(periods):
            tau = _tau(k, n, rng)
            traj_eta, traj_nu = _truth_period(plant, eta, nu, tau, 0.5 * k)
            filt.run(sched, k * N_SUB, tau, traj_eta, traj_nu, out_x, out_std)
            eta, nu = traj_eta[-1].copy(), traj_nu[-1].copy()
            xs.append(out_x[::5].copy())
            ss.append(out_std[::5].copy())
        est[every], std[every] = np.array(xs)[10:], np.array(ss)[10:]
    np.testing.assert_allclose(std[5], std[1], rtol=0.02)
    assert np.max(np.abs(est[5] - est[1]) / std[1]) < 0.3


def test_covariance_step_must_divide_the_period() -> None:
    filt = NavigationFilter(torpedo(), 1, DT, covariance_every=5)
    sched = schedule(SensorSuite(), 1, 100, DT, np.random.default_rng(0))
    eta, nu = _start(1, np.random.default_rng(0))
    filt.reset(eta, nu, sched)
    traj = np.zeros((8, 1, 5))
    out = np.empty((8, 1, 10))
    with pytest.raises(ValueError, match="covariance_every = 5"):
        filt.run(sched, 0, np.zeros((1, 5)), traj, traj, out, out.copy())
    with pytest.raises(ValueError, match="covariance_every"):
        NavigationFilter(torpedo(), 1, DT, covariance_every=0)
