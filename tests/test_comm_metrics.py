"""Link metrics from logged traffic (docs/metrics.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from auvdmpc.metrics.comm import comm_metrics, comm_summary


def dataset(rate: float) -> xr.Dataset:
    # 2 vehicles, 4 periods of 0.5 s: 30 + 10 bytes in the busiest period
    sent = np.array([[30.0, 10.0], [0.0, 0.0], [5.0, 5.0], [0.0, 20.0]])
    ones = np.ones((4, 2), dtype=np.int32)
    return xr.Dataset(
        {
            "bytes_sent": (("period", "auv"), sent),
            "messages_sent": (("period", "auv"), ones),
            "messages_received": (("period", "auv"), 2 * ones),
            "messages_lost": (("period", "auv"), 0 * ones),
            "messages_corrupt": (("period", "auv"), ones),
        },
        attrs={"controller_period": 0.5, "channel_bit_rate": rate},
    )


def test_bit_rates_and_utilisation() -> None:
    m = comm_metrics(dataset(1000.0))
    assert m["fleet_bit_rate_bps"] == pytest.approx(8 * 70 / 2.0)
    assert m["fleet_bit_rate_max_period_bps"] == pytest.approx(8 * 40 / 0.5)
    assert m["bit_rate_per_vehicle_bps"] == pytest.approx(8 * 70 / 2.0 / 2)
    assert m["channel_utilisation"] == pytest.approx(280.0 / 1000.0)
    assert (m["messages_sent"], m["messages_received"], m["messages_corrupt"]) == (8, 16, 8)


def test_ideal_channel_has_no_utilisation_and_old_runs_no_link_metrics() -> None:
    assert math.isnan(comm_metrics(dataset(0.0))["channel_utilisation"])
    assert comm_metrics(xr.Dataset()) == {}


def test_summary_line() -> None:
    line = comm_summary(comm_metrics(dataset(1000.0)))
    assert line is not None and "1000 bit/s channel" in line and "utilisation 28.0%" in line
    ideal = comm_summary(comm_metrics(dataset(0.0)))
    assert ideal is not None and "ideal channel" in ideal and "utilisation" not in ideal
    assert comm_summary({"rms_formation_error_m": 0.1}) is None
