"""``auvdmpc reproduce --quick``: the whole pipeline end to end on short runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from auvdmpc.cli import main
from auvdmpc.experiments.reproduce import RUNS


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--quiet", "--out", str(out)]) == 0
    return out


def test_every_run_figure_and_report_is_written(reproduced: Path) -> None:
    for spec in RUNS:
        metrics = json.loads((reproduced / "runs" / spec.name / "metrics.json").read_text())
        assert metrics["requested_duration_s"] == 40.0
        assert (reproduced / "runs" / spec.name / "result.nc").stat().st_size > 0
    figures = sorted(p.name for p in (reproduced / "figures").glob("*.png"))
    for n in range(4, 19):
        assert any(name.startswith(f"fig{n:02d}") for name in figures), n
    html = (reproduced / "report.html").read_text()
    md = (reproduced / "report.md").read_text()
    for text in (html, md):
        assert "11.75" in text and "57.91" in text and "43.62" in text
        assert "paper-literal" in text
        assert "r_s" in text
    check = json.loads((reproduced / "collision_check.json").read_text())
    assert set(check["schemes"]) == {"a", "b"}
    assert len(check["rows"]) == 2 * 2 * check["n_seeds"]


def test_rerun_reuses_finished_runs(reproduced: Path) -> None:
    before = {
        spec.name: (reproduced / "runs" / spec.name / "result.nc").stat().st_mtime_ns
        for spec in RUNS
    }
    assert main(["reproduce", "--quick", "--quiet", "--out", str(reproduced)]) == 0
    after = {
        spec.name: (reproduced / "runs" / spec.name / "result.nc").stat().st_mtime_ns
        for spec in RUNS
    }
    assert before == after
