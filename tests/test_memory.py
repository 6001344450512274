"""A 3600 s run in bounded memory: results stream to disk, nothing grows with time.

Two AUVs, one hour of simulated time, logging every 5 plant steps of 0.02 s: the logs are
estimated at about 26 MB (``Scenario.memory_bytes``); with ``output.stream_above_mb: 4``
the run holds blocks of about 0.5 MB and appends them to its file. The resident set
size (psutil) is sampled every 360 simulated seconds; it must not grow with time, and the
run must never hold a sizeable part of its logs. The streamed file then holds the whole
run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import psutil
import xarray as xr

from auvdmpc.config import parse_scenario
from auvdmpc.experiments.runner import simulate, write_run

LONG = """
name: hour
duration: 3600.0
plant_step: 0.02
formation: {kind: line, n_auv: 2, spacing: 8.0}
initial: {kind: explicit, eta: [[28.0, -4.0, -2.0, 0.05, 1.2], [31.0, 5.0, -4.0, -0.05, 2.0]]}
observer: {compare: []}
output: {log_every: 5, stream_above_mb: 4.0}
"""


def test_hour_long_run_streams_and_does_not_grow(tmp_path: Path) -> None:
    scenario = parse_scenario(LONG)
    estimate = scenario.memory_bytes()
    assert estimate > 20e6  # what holding the logs would cost
    # compile and import everything first, the streaming machinery included
    warm_up = parse_scenario(LONG.replace("duration: 3600.0", "duration: 5.0"))
    simulate(
        warm_up.model_copy(
            update={"output": warm_up.output.model_copy(update={"stream_above_mb": 0.01})}
        )
    )
    process = psutil.Process()
    before = process.memory_info().rss
    samples: list[int] = []

    def progress(done: int, total: int) -> None:
        if done % 720 == 0:
            samples.append(process.memory_info().rss)

    run = simulate(scenario, progress=progress)
    assert run.complete
    assert len(samples) == 10
    growth = max(samples) - samples[0]
    assert growth < 0.1 * estimate, f"RSS grew by {growth / 1e6:.1f} MB over the run"
    held = max(samples) - before
    assert held < 0.25 * estimate, f"the run held {held / 1e6:.1f} MB of {estimate / 1e6:.1f}"
    out = write_run(run, tmp_path / "hour")
    with xr.open_dataset(out / "result.nc", engine="h5netcdf") as ds:
        assert ds.sizes["time"] == 3600 * 10 and ds.sizes["period"] == 7200
        np.testing.assert_allclose(ds["time"].values[-1], 3600.0 - 0.1)
        assert np.isfinite(ds["eta"].values).all()
        assert ds.attrs["complete"] == 1
    assert run.metrics["max_tau_violation"] == 0.0
