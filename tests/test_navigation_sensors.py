"""Navigation sensors: sample times, latency, dropouts, outages, noise, seeds, bad settings."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import binom, chi2

from auvdmpc.navigation import (
    AhrsSettings,
    DepthSettings,
    DvlSettings,
    FilterSettings,
    FixSettings,
    NavigationFilter,
    SensorSuite,
    schedule,
)
from auvdmpc.navigation.sensors import sample_step
from auvdmpc.vehicle import torpedo

DT = 0.01


def test_samples_at_each_rate_with_latency_in_arrival_order() -> None:
    suite = SensorSuite(
        dvl=DvlSettings(rate=5.0), ahrs=AhrsSettings(rate=10.0), depth=None,
        fix=FixSettings(rate=1.0, latency=0.37),
    )  # fmt: skip
    s = schedule(suite, 3, 1000, DT, np.random.default_rng(0))
    for i in range(3):
        rows = slice(s.auv_ptr[i], s.auv_ptr[i + 1])
        comp, taken, arrival = s.component[rows], s.taken[rows], s.arrival[rows]
        np.testing.assert_array_equal(np.unique(taken[comp == 5]), np.arange(20, 1001, 20))
        np.testing.assert_array_equal(np.unique(taken[comp == 8]), np.arange(10, 1001, 10))
        np.testing.assert_array_equal(np.unique(taken[comp == 0]), np.arange(100, 1001, 100))
        fix = comp < 3
        np.testing.assert_array_equal(arrival[fix] - taken[fix], 37)
        np.testing.assert_array_equal(arrival[~fix], taken[~fix])
        assert np.all(np.diff(arrival) >= 0)
        assert np.all(s.delayed[rows] == fix)
        np.testing.assert_array_equal(np.diff(s.taken[s.by_taken[rows]]) >= 0, True)
    assert set(np.flatnonzero(s.angle)) == set(np.flatnonzero(np.isin(s.component, (3, 4))))


def test_outage_windows_and_random_dropouts() -> None:
    p = 0.3
    suite = SensorSuite(
        dvl=DvlSettings(rate=10.0, dropout_probability=p), ahrs=None, depth=None,
        fix=FixSettings(outages=((20.0, 80.0), (150.0, 160.0))),
    )  # fmt: skip
    n_auv, n_steps = 4, 20000
    s = schedule(suite, n_auv, n_steps, DT, np.random.default_rng(1))
    t = s.taken[s.component == 0] * DT
    assert not np.any(((t >= 20) & (t < 80)) | ((t >= 150) & (t < 160)))
    assert np.count_nonzero(s.component == 0) == n_auv * (200 - 60 - 10)
    # a lost DVL sample loses its three components together
    per_sample = [np.unique(s.taken[s.component == c]).size for c in (5, 6, 7)]
    assert per_sample[0] == per_sample[1] == per_sample[2]
    kept = np.count_nonzero(s.component == 5)
    n = n_auv * 2000
    lo, hi = binom.ppf([0.0005, 0.9995], n, 1 - p)
    assert lo <= kept <= hi


def test_noise_has_the_set_standard_deviation_and_the_seed_fixes_it() -> None:
    suite = SensorSuite(dvl=DvlSettings(sigma=0.02), ahrs=None, depth=None, fix=None)
    s = schedule(suite, 2, 50000, DT, np.random.default_rng(7))
    n = s.noise.size
    stat = float(np.sum(s.noise**2) / 0.02**2)
    lo, hi = chi2.ppf([0.0005, 0.9995], n)
    assert lo <= stat <= hi
    np.testing.assert_allclose(s.variance, 0.02**2)
    again = schedule(suite, 2, 50000, DT, np.random.default_rng(7))
    np.testing.assert_array_equal(again.noise, s.noise)
    other = schedule(suite, 2, 50000, DT, np.random.default_rng(8))
    assert not np.array_equal(other.noise, s.noise)


@pytest.mark.parametrize(
    ("make", "name", "value"),
    [
        (lambda: DvlSettings(rate=0.0), "navigation.dvl.rate", "0.0"),
        (lambda: DvlSettings(sigma=-0.1), "navigation.dvl.sigma", "-0.1"),
        (
            lambda: AhrsSettings(dropout_probability=1.0),
            "navigation.ahrs.dropout_probability",
            "1.0",
        ),
        (lambda: AhrsSettings(rate_sigma=math.nan), "navigation.ahrs.rate_sigma", "nan"),
        (lambda: DepthSettings(latency=-1.0), "navigation.depth.latency", "-1.0"),
        (lambda: DepthSettings(outages=((5.0, 3.0),)), "navigation.depth.outages", "(5.0, 3.0)"),
        (lambda: FixSettings(rate=1.0, latency=1.5), "navigation.fix.latency", "1.5"),
        (lambda: FilterSettings(force_noise=-1.0), "navigation.filter.force_noise", "-1.0"),
        (lambda: FilterSettings(initial_position_std=0.0), "initial_position_std", "0.0"),
    ],
)
def test_bad_settings_are_named(make, name: str, value: str) -> None:
    with pytest.raises(ValueError, match="expected") as info:
        make()
    assert name in str(info.value)
    assert value in str(info.value)


def test_a_rate_off_the_plant_step_grid_is_named() -> None:
    suite = SensorSuite(dvl=DvlSettings(rate=3.0))
    with pytest.raises(ValueError, match=r"navigation\.dvl\.rate: .*3\.0 Hz"):
        schedule(suite, 1, 100, DT, np.random.default_rng(0))


def test_non_finite_input_raises_and_changes_nothing() -> None:
    suite = SensorSuite()
    s = schedule(suite, 2, 500, DT, np.random.default_rng(0))
    filt = NavigationFilter(torpedo(), 2, DT)
    filt.reset(np.zeros((2, 5)), np.zeros((2, 5)), s)
    x0, p0 = filt.x.copy(), filt.P.copy()
    traj = np.zeros((51, 2, 5))
    traj[30, 1, 2] = np.nan
    out = np.empty((51, 2, 10))
    with pytest.raises(ValueError, match="finite"):
        filt.run(s, 0, np.zeros((2, 5)), traj, np.zeros((51, 2, 5)), out, out.copy())
    np.testing.assert_array_equal(filt.x, x0)
    np.testing.assert_array_equal(filt.P, p0)
    with pytest.raises(ValueError, match="nominal: expected 1 or 2"):
        NavigationFilter([torpedo()] * 3, 2, DT)


def test_sample_step_is_the_gcd_of_periods_and_latencies() -> None:
    dt = 0.01
    assert sample_step(SensorSuite(), dt) == 5  # AHRS 20 Hz, fix latency 0.5 s
    assert sample_step(SensorSuite(fix=FixSettings(latency=0.33)), dt) == 1
    assert sample_step(SensorSuite(ahrs=None, depth=None), dt) == 10  # DVL 20, fix 100, 50
    assert sample_step(SensorSuite(dvl=None, ahrs=None, depth=None, fix=None), dt) == 0
