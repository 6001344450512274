"""Observer metrics against closed forms: settling times, RMS/max after settling, chattering."""

from __future__ import annotations

import numpy as np
import pytest

from auvdmpc.metrics.observer import (
    chattering,
    error_norm,
    error_statistics,
    settling_time,
    settling_time_absolute,
)


def test_settling_time_of_exponential_decay_is_the_first_sample_after_ln_20() -> None:
    t = np.linspace(0.0, 10.0, 10001)
    x = 3.0 * np.exp(-t)  # peak 3 at t = 0; inside 5 % of it from ln(20) on
    ts = settling_time(t, x)
    assert isinstance(ts, np.ndarray) and ts.shape == ()
    assert np.log(20.0) <= ts < np.log(20.0) + 1e-3
    ts_abs = settling_time_absolute(t, x, 0.3)  # 3 exp(-t) <= 0.3 from ln(10)
    assert np.log(10.0) <= ts_abs < np.log(10.0) + 1e-3


def test_settling_time_counts_only_the_last_exit_from_the_band() -> None:
    t = np.arange(7.0)
    x = np.array([1.0, 0.01, 0.2, 0.01, 0.06, 0.04, 0.0])  # band 0.05: last outside at t = 4
    assert settling_time(t, x) == 5.0
    assert settling_time(t, x, band=0.1) == 3.0
    assert settling_time_absolute(t, x, 0.5) == 1.0


def test_settling_time_edge_cases() -> None:
    t = np.arange(4.0)
    assert np.isnan(settling_time(t, np.array([1.0, 0.0, 0.0, 0.9])))  # ends outside
    assert settling_time(t, np.zeros(4)) == 0.0  # zero peak: settled from the start
    assert np.isnan(settling_time(t, np.array([1.0, 0.0, 0.0, np.nan])))  # NaN is outside
    assert settling_time_absolute(t, np.array([0.1, 0.1, 0.1, 0.1]), 0.5) == 0.0


def test_settling_time_per_column_equals_column_by_column() -> None:
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 5.0, 200)
    x = np.abs(rng.normal(size=(200, 3, 2))) * np.exp(-t)[:, None, None]
    both = settling_time(t, x)
    assert isinstance(both, np.ndarray) and both.shape == (3, 2)
    for i in range(3):
        for j in range(2):
            assert both[i, j] == settling_time(t, x[:, i, j])


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: settling_time(np.arange(3.0), np.ones(3), band=0.0), "band"),
        (lambda: settling_time(np.arange(3.0), np.ones(3), band=1.0), "band"),
        (lambda: settling_time(np.arange(3.0), np.ones(4)), "err_norm"),
        (lambda: settling_time(np.array([0.0, 1.0, 1.0]), np.ones(3)), "increasing"),
        (lambda: settling_time(np.zeros((3, 1)), np.ones(3)), "t:"),
        (lambda: settling_time_absolute(np.arange(3.0), np.ones(3), -1.0), "threshold"),
        (lambda: error_statistics(np.arange(3.0), np.ones((3, 2)), np.zeros(3)), "t_settle"),
        (lambda: chattering(np.arange(3.0), np.ones((2, 5))), "signal"),
        (lambda: error_norm(np.ones((3, 5)), np.ones((3, 4))), "tau_d_hat"),
    ],
)
def test_invalid_arguments_raise(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()


def test_error_statistics_of_a_sine_after_settling() -> None:
    omega = 2.0
    t = np.linspace(0.0, 10.0 * np.pi, 200001)  # whole periods after t = pi
    x = np.where(t < np.pi, 50.0, 3.0 * np.abs(np.sin(omega * t)))
    stats = error_statistics(t, x, np.pi)
    assert stats["rms"] == pytest.approx(3.0 / np.sqrt(2.0), rel=1e-4)
    assert stats["max"] == pytest.approx(3.0, rel=1e-8)
    full = error_statistics(t, x, 0.0)
    assert full["max"] == 50.0


def test_error_statistics_per_column_windows_and_nan() -> None:
    t = np.arange(5.0)
    x = np.array([[9.0, 9.0], [3.0, 9.0], [4.0, 9.0], [0.0, 1.0], [0.0, 1.0]])
    stats = error_statistics(t, x, np.array([1.0, 3.0]))
    np.testing.assert_allclose(stats["rms"], [np.sqrt(25.0 / 4.0), 1.0])
    np.testing.assert_allclose(stats["max"], [4.0, 1.0])
    never = error_statistics(t, x[:, 0], float("nan"))
    assert np.isnan(never["rms"]) and np.isnan(never["max"])
    assert np.isnan(error_statistics(t, x[:, 0], 10.0)["rms"])


def test_chattering_is_total_variation_per_second() -> None:
    omega, amp = 3.0, 2.0
    t = np.linspace(0.0, 4.0 * 2.0 * np.pi / omega, 40001)  # four whole periods
    x = amp * np.sin(omega * t)
    # total variation of a sine is 4 A per period of 2 pi / omega seconds
    assert chattering(t, x) == pytest.approx(2.0 * amp * omega / np.pi, rel=1e-6)
    ramp = np.stack([5.0 * t, -t], axis=1)
    np.testing.assert_allclose(chattering(t, ramp), [5.0, 1.0])
    assert chattering(t, np.full(t.size, 7.0)) == 0.0


def test_error_norm_is_the_euclidean_norm_over_dof() -> None:
    est = np.zeros((2, 3, 5))
    true = np.zeros((2, 3, 5))
    est[..., 0] = 3.0
    true[..., 1] = 4.0
    np.testing.assert_allclose(error_norm(est, true), np.full((2, 3), 5.0))
