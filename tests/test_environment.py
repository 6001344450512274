"""External disturbance (eq. 65), ocean currents and sensor noise."""

from __future__ import annotations

import numpy as np
import pytest

from auvdmpc.environment import (
    ConstantCurrent,
    GaussMarkovCurrent,
    NoDisturbance,
    PaperDisturbance,
    SensorNoise,
    make_current,
    paper_tau_c,
)


def _eq65(t: float, nu: np.ndarray) -> np.ndarray:
    """Eq. (65) as printed, one line per DOF."""
    u, v, w, q, r = nu
    return np.array(
        [
            0.1 * np.sign(u) + 0.2 * np.sin(0.1 * t),
            0.1 * np.sign(v) + 0.3 * np.sin(0.3 * t),
            0.08 * np.sign(w) + 0.2 * np.sin(0.5 * t),
            0.02 * np.sign(q) + 0.1 * np.sin(0.3 * t),
            0.05 * np.sign(r) + 0.1 * np.sin(0.3 * t),
        ]
    )


@pytest.mark.parametrize("t", [0.0, 1.3, 17.0, 599.99])
@pytest.mark.parametrize(
    "nu",
    [
        [0.5, -0.2, 0.1, -0.01, 0.02],
        [0.0, 0.0, 0.0, 0.0, 0.0],  # sign(0) = 0
        [-1.0, 0.0, 2.0, 0.0, -0.3],
    ],
)
def test_paper_disturbance_is_eq_65(t, nu):
    nu_arr = np.array(nu)
    np.testing.assert_allclose(paper_tau_c(t, nu_arr, 1.0), _eq65(t, nu_arr), atol=1e-15)
    np.testing.assert_allclose(paper_tau_c(t, nu_arr, 2.5), 2.5 * _eq65(t, nu_arr), atol=1e-15)
    dist = PaperDisturbance()
    np.testing.assert_allclose(dist.evaluate(t, nu_arr), _eq65(t, nu_arr), atol=1e-15)
    fleet = np.stack([nu_arr, -nu_arr])
    np.testing.assert_allclose(
        dist.evaluate(t, fleet), np.stack([_eq65(t, nu_arr), _eq65(t, -nu_arr)]), atol=1e-15
    )
    np.testing.assert_array_equal(NoDisturbance().evaluate(t, fleet), np.zeros((2, 5)))


def test_disturbance_gain_is_validated():
    assert NoDisturbance().gain == 0.0
    with pytest.raises(ValueError, match="paper_gain"):
        PaperDisturbance(-1.0)


def test_constant_current():
    cur = ConstantCurrent([0.2, -0.1, 0.0])
    out = cur.sample(np.linspace(0.0, 1.0, 7))
    np.testing.assert_array_equal(out, np.tile([0.2, -0.1, 0.0], (7, 1)))
    with pytest.raises(ValueError, match="velocity"):
        ConstantCurrent([0.1, 0.2])


def test_gauss_markov_stationary_statistics():
    mean = np.array([0.3, -0.1, 0.02])
    sigma = np.array([0.05, 0.1, 0.01])
    tc = 10.0
    dt = 0.5
    cur = GaussMarkovCurrent(mean, sigma, tc, seed=11, step=dt)
    x = cur.sample(np.arange(200_000) * dt)
    # ~ n dt / (2 T) = 5000 independent samples: standard errors ~ 1-2 %.
    np.testing.assert_allclose(x.mean(axis=0), mean, atol=0.05 * sigma.max())
    np.testing.assert_allclose(x.std(axis=0), sigma, rtol=0.05)
    z = (x - mean) / sigma
    for lag in (5, 20, 40):  # tau = T/4, T, 2T
        rho = np.mean(z[:-lag] * z[lag:], axis=0)
        np.testing.assert_allclose(rho, np.exp(-lag * dt / tc), atol=0.05)


def test_gauss_markov_step_is_the_exact_discretisation():
    # Normalised one-step innovations of the exact scheme are N(0, 1) and independent of the
    # previous state, for a step comparable with T (an Euler step would fail both).
    step, tc, sigma = 2.0, 5.0, 0.2
    x = GaussMarkovCurrent([0, 0, 0], sigma, tc, seed=4, step=step).sample(np.arange(50_000) * step)
    decay = np.exp(-step / tc)
    innov = (x[1:] - decay * x[:-1]) / (sigma * np.sqrt(1 - decay**2))
    np.testing.assert_allclose(innov.mean(axis=0), 0.0, atol=0.02)
    np.testing.assert_allclose(innov.std(axis=0), 1.0, atol=0.02)
    np.testing.assert_allclose(np.mean(innov * x[:-1] / sigma, axis=0), 0.0, atol=0.02)


def test_gauss_markov_is_a_function_of_time_and_seed():
    times = np.linspace(0.0, 100.0, 10_001)  # the 0.01 s grid
    whole = GaussMarkovCurrent([0.1, 0, 0], 0.05, 60.0, seed=7).sample(times)
    other = GaussMarkovCurrent([0.1, 0, 0], 0.05, 60.0, seed=8).sample(times)
    assert np.abs(whole - other).max() > 1e-3
    # Asked period by period (as a closed loop does), or backwards: the same values.
    chunked = GaussMarkovCurrent([0.1, 0, 0], 0.05, 60.0, seed=7)
    parts = [chunked.sample(times[k : k + 51]) for k in range(0, 10_000, 50)]
    np.testing.assert_allclose(np.concatenate([p[:-1] for p in parts]), whole[:-1], atol=1e-15)
    backwards = GaussMarkovCurrent([0.1, 0, 0], 0.05, 60.0, seed=7).sample(times[::-1])
    np.testing.assert_allclose(backwards[::-1], whole, atol=1e-15)
    # Off the grid: linear interpolation between neighbouring grid values.
    mid = GaussMarkovCurrent([0.1, 0, 0], 0.05, 60.0, seed=7).sample(np.array([0.0125]))
    np.testing.assert_allclose(mid[0], 0.75 * whole[1] + 0.25 * whole[2], atol=1e-15)


def test_gauss_markov_validation_and_factory():
    with pytest.raises(ValueError, match="time_constant"):
        GaussMarkovCurrent([0, 0, 0], 0.1, 0.0, seed=1)
    with pytest.raises(ValueError, match="sigma"):
        GaussMarkovCurrent([0, 0, 0], -0.1, 1.0, seed=1)
    with pytest.raises(ValueError, match="times"):
        GaussMarkovCurrent([0, 0, 0], 0.1, 1.0, seed=1).sample([-1.0, 0.0])
    with pytest.raises(ValueError, match="step"):
        GaussMarkovCurrent([0, 0, 0], 0.1, 1.0, seed=1, step=0.0)
    assert make_current("none") is None
    assert isinstance(make_current("constant", velocity=[0.1, 0, 0]), ConstantCurrent)
    assert isinstance(make_current("gauss_markov", sigma=0.1, seed=2), GaussMarkovCurrent)
    with pytest.raises(ValueError, match=r"current\.kind"):
        make_current("tidal")


def test_sensor_noise():
    eta = np.tile([1.0, 2.0, 3.0, 0.1, 0.2], (4, 1))
    nu = np.tile([0.5, 0.0, 0.0, 0.0, 0.01], (4, 1))
    eta0, nu0 = eta.copy(), nu.copy()
    off = SensorNoise()
    assert not off.enabled
    e, n = off.apply(eta, nu)
    np.testing.assert_array_equal(e, eta)
    np.testing.assert_array_equal(n, nu)
    assert e is not eta

    noise = SensorNoise(position_sigma=0.5, attitude_sigma=0.01, velocity_sigma=0.02, seed=9)
    draws = [noise.apply(eta, nu) for _ in range(5000)]
    np.testing.assert_array_equal(eta, eta0)  # never mutated
    np.testing.assert_array_equal(nu, nu0)
    de = np.stack([d[0] for d in draws]) - eta
    dn = np.stack([d[1] for d in draws]) - nu
    np.testing.assert_allclose(de[..., :3].std(), 0.5, rtol=0.03)
    np.testing.assert_allclose(de[..., 3:].std(), 0.01, rtol=0.03)
    np.testing.assert_allclose(dn.std(), 0.02, rtol=0.03)
    np.testing.assert_allclose(de.mean(), 0.0, atol=0.01)

    again = SensorNoise(position_sigma=0.5, attitude_sigma=0.01, velocity_sigma=0.02, seed=9)
    first = again.apply(eta, nu)
    np.testing.assert_array_equal(first[0], draws[0][0])
    np.testing.assert_array_equal(first[1], draws[0][1])
    with pytest.raises(ValueError, match="position_sigma"):
        SensorNoise(position_sigma=-1.0)
