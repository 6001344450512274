"""Result files: NetCDF round trip, atomic writes, JSON without NaN."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from auvdmpc import results
from auvdmpc.results import atomic_write_text, load_result, write_dataset, write_json
from synthetic import synthetic_result


def test_dataset_round_trips_through_netcdf(tmp_path: Path) -> None:
    ds = synthetic_result("a", duration=10.0)
    write_dataset(tmp_path / "result.nc", ds)
    write_json(tmp_path / "metrics.json", {"x": 1.0, "nan": float("nan"), "arr": np.arange(3)})
    back, metrics = load_result(tmp_path)
    for name in ds.data_vars:
        np.testing.assert_array_equal(back[name].values, ds[name].values)
        assert back[name].attrs["units"] == ds[name].attrs["units"]
    assert back.attrs["scheme"] == ds.attrs["scheme"]
    assert metrics == {"x": 1.0, "nan": None, "arr": [0, 1, 2]}


def test_failed_write_leaves_nothing_behind(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "result.nc"
    ds = synthetic_result("a", duration=5.0)

    def boom(*args: object, **kwargs: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(type(ds), "to_netcdf", boom)
    with pytest.raises(OSError):
        write_dataset(target, ds)
    assert list(tmp_path.iterdir()) == []


def test_atomic_text_replaces_whole_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "m.json"
    atomic_write_text(path, "old")

    def fail_replace(src: str, dst: object) -> None:
        raise OSError("interrupted")

    monkeypatch.setattr(results.os, "replace", fail_replace)
    with pytest.raises(OSError):
        atomic_write_text(path, "new")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]


def test_json_is_strict(tmp_path: Path) -> None:
    write_json(tmp_path / "m.json", {"inf": float("inf"), "nested": {"v": [1.0, float("nan")]}})
    text = (tmp_path / "m.json").read_text()
    assert json.loads(text) == {"inf": None, "nested": {"v": [1.0, None]}}
