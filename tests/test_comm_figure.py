"""The bandwidth figure: data in, PNG out; bad tables are clear errors."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from auvdmpc.comm_figure import bandwidth_figure, main


def table() -> pd.DataFrame:
    rows = []
    for rate in (13000.0, 1200.0, 95.0, 19.0):
        for thr in (0.0, 0.3):
            for seed in range(3):
                rows.append(
                    {
                        "bit_rate_per_vehicle_bps": rate * (0.2 if thr else 1.0),
                        "rms_formation_error_m": 0.01 + 0.001 * seed + 1.0 / rate,
                        "min_pair_distance_m": 3.5 + seed,
                        "comm.trigger.threshold": thr,
                    }
                )
    return pd.DataFrame(rows)


def test_writes_a_png(tmp_path: Path) -> None:
    out = bandwidth_figure(table(), tmp_path / "f" / "bw.png", group="comm.trigger.threshold")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert list(out.parent.iterdir()) == [out]  # no temporary file left


def test_bad_tables(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ValueError, match="min_pair_distance_m"):
        bandwidth_figure(table().drop(columns="min_pair_distance_m"), tmp_path / "x.png")
    with pytest.raises(ValueError, match="group"):
        bandwidth_figure(table(), tmp_path / "x.png", group="group")
    assert main([str(tmp_path / "missing.csv"), str(tmp_path / "x.png")]) == 2
    assert capsys.readouterr().err.startswith("error: ")
    csv = tmp_path / "t.csv"
    table().to_csv(csv, index=False)
    assert main([str(csv), str(tmp_path / "ok.png")]) == 0


def test_group_read_from_a_section_valued_column(tmp_path: Path) -> None:
    t = table()
    t["comm"] = [
        repr({"channel": "acoustic", "trigger": {"threshold": thr}})
        for thr in t.pop("comm.trigger.threshold")
    ]
    out = bandwidth_figure(t, tmp_path / "bw.png", group="comm.trigger.threshold")
    assert out.exists()
