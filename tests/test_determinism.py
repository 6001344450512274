"""Determinism of the result files (docs/results.md, "Determinism").

The same scenario and seed give byte-identical ``result.nc`` and ``metrics.json`` when the
wall times are not recorded (``output.timings: false``); with them recorded, everything
but the timing variables and attributes is identical; changing only the seed changes the
files. The scenario uses every random stream: random initial states, random model
errors, a Gauss-Markov current, sensor noise and message losses.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from auvdmpc.config import parse_scenario
from auvdmpc.experiments.runner import simulate, write_run
from auvdmpc.results import TIMING_ATTRIBUTES, TIMING_VARIABLES, write_dataset

RANDOM = """
name: seeded
seed: {seed}
duration: 10.0
formation: {{kind: line, n_auv: 3, spacing: 8.0}}
uncertainty: {{kind: random}}
disturbance:
  current: {{kind: gauss_markov, velocity: [0.05, 0.0, 0.0]}}
  sensor_noise: {{position_sigma: 0.1, velocity_sigma: 0.005}}
faults:
  comm: {{loss_probability: 0.2, burst_length: 2}}
output: {{timings: {timings}{extra}}}
"""


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _run_files(tmp: Path, name: str, seed: int, timings: bool, extra: str = "") -> Path:
    text = RANDOM.format(seed=seed, timings=str(timings).lower(), extra=extra)
    return write_run(simulate(parse_scenario(text)), tmp / name)


@pytest.mark.parametrize("extra", ["", ", stream_above_mb: 0.02"], ids=["memory", "streamed"])
def test_same_seed_gives_byte_identical_files(tmp_path: Path, extra: str) -> None:
    first = _run_files(tmp_path, "first", 3, timings=False, extra=extra)
    second = _run_files(tmp_path, "second", 3, timings=False, extra=extra)
    for name in ("result.nc", "metrics.json"):
        assert _digest(first / name) == _digest(second / name), name
    with xr.open_dataset(first / "result.nc", engine="h5netcdf") as ds:
        assert ds.attrs["messages_lost"] > 0  # the loss stream was used
        assert float(ds["qp_time"].max()) == 0.0 and ds.attrs["wall_time"] == 0.0


def test_changing_only_the_seed_changes_the_files(tmp_path: Path) -> None:
    first = _run_files(tmp_path, "first", 3, timings=False)
    other = _run_files(tmp_path, "other", 4, timings=False)
    assert _digest(first / "result.nc") != _digest(other / "result.nc")
    with (
        xr.open_dataset(first / "result.nc", engine="h5netcdf") as a,
        xr.open_dataset(other / "result.nc", engine="h5netcdf") as b,
    ):
        assert not np.allclose(a["eta"].values[0], b["eta"].values[0])  # initial states
        assert a.attrs["messages_lost"] != b.attrs["messages_lost"]


def test_with_timings_only_the_timings_differ(tmp_path: Path) -> None:
    first = _run_files(tmp_path, "first", 5, timings=True)
    second = _run_files(tmp_path, "second", 5, timings=True)
    with (
        xr.open_dataset(first / "result.nc", engine="h5netcdf") as a,
        xr.open_dataset(second / "result.nc", engine="h5netcdf") as b,
    ):
        assert set(a.variables) == set(b.variables)
        for name in a.variables:
            if name in TIMING_VARIABLES:
                assert float(a[name].max()) > 0.0
                continue
            x, y = a[name].values, b[name].values
            if x.dtype.kind == "f":
                assert np.array_equal(x, y, equal_nan=True), name
            else:
                assert np.array_equal(x, y), name
        assert set(a.attrs) == set(b.attrs)
        for key in a.attrs:
            if key not in TIMING_ATTRIBUTES:
                x, y = np.asarray(a.attrs[key]), np.asarray(b.attrs[key])
                nan_ok = x.dtype.kind == "f"  # an unmeasured quantity is NaN in both runs
                assert np.array_equal(x, y, equal_nan=nan_ok), key


def test_writing_a_dataset_twice_gives_the_same_bytes(tmp_path: Path) -> None:
    run = simulate(parse_scenario(RANDOM.format(seed=1, timings="true", extra="")))
    write_dataset(tmp_path / "one.nc", run.dataset)
    time.sleep(1.1)  # HDF5 object timestamps, were they written, have a 1 s resolution
    write_dataset(tmp_path / "two.nc", run.dataset)
    assert _digest(tmp_path / "one.nc") == _digest(tmp_path / "two.nc")
