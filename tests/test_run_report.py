"""``auvdmpc report`` and ``auvdmpc run --report``: figures and report.html of result folders."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from auvdmpc.cli import main
from auvdmpc.experiments.runner import RunResult, write_run
from auvdmpc.metrics.run import compute_metrics
from auvdmpc.results import load_result
from synthetic import synthetic_result


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Two result folders as ``auvdmpc run`` writes them (synthetic runs a and c)."""
    root = tmp_path_factory.mktemp("results")
    out = []
    for scheme, seed in (("a", 1), ("c", 3)):
        ds = synthetic_result(scheme, duration=20.0, seed=seed)
        out.append(write_run(RunResult(ds, compute_metrics(ds)), root / f"run-{scheme}"))
    return out


def test_report_of_two_folders_side_by_side(folders: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "both"
    assert main(["report", *map(str, folders), "--out", str(out), "--quiet"]) == 0
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    # one observer figure per run (each logs its estimates), the others side by side
    assert figures == [
        "forces.png",
        "formation_errors.png",
        "observer_errors_0.png",
        "observer_errors_1.png",
        "pair_distances.png",
        "paths.png",
        "solve_times.png",
    ]
    md = (out / "report.md").read_text(encoding="utf-8")
    assert md.index("## Summary") < md.index("## Metrics of every run")
    summary = md.split("## Summary")[1].split("\n## ")[0]
    for folder in folders:
        _, metrics = load_result(folder)
        assert f"| {folder.name} |" in summary  # one headline row per run
        # the figures of the summary are the run's own metrics, read from its folder
        assert f"{metrics['min_pair_distance_m']:.4g}" in summary
        # links to the results lead out of the report folder, relative
        assert f"../{folder.parent.name}/{folder.name}/result.nc" in md or (
            os.path.relpath(folder / "result.nc", out) in md
        )
    for section in ("Comparison with the paper's claims", "Table 2 analogue"):
        assert section not in md  # nothing to compare for runs of one's own
    page = (out / "report.html").read_text(encoding="utf-8")
    assert page.count('<img src="data:image/png;base64,') == len(figures)


def test_run_report_writes_the_figures_beside_the_result(tmp_path: Path) -> None:
    out = tmp_path / "mine"
    args = ["run", "paper", "--duration", "4", "--out", str(out), "--report", "--quiet"]
    assert main(args) == 0
    assert (out / "result.nc").is_file() and (out / "report.html").is_file()
    assert (out / "figures" / "paths.png").is_file()
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "(result.nc)" in md and "(metrics.json)" in md
    metrics = json.loads((out / "metrics.json").read_text())
    assert f"{metrics['rms_formation_error_m']:.4g}" in md.split("## Summary")[1]


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda root: root / "absent", "not a directory"),
        (lambda root: root, "no result.nc and no metrics.json"),
        (lambda root: _broken(root), "cannot read it"),
    ],
)
def test_bad_folders_exit_2_with_one_line(
    make: object, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = make(tmp_path)  # type: ignore[operator]
    assert main(["report", str(folder), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "report.html").exists()


def _broken(root: Path) -> Path:
    folder = root / "broken"
    folder.mkdir()
    (folder / "result.nc").write_bytes(b"not netcdf")
    (folder / "metrics.json").write_text("{}")
    return folder


def test_several_folders_need_out(folders: list[Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", *map(str, folders), "--quiet"]) == 2
    assert capsys.readouterr().err.startswith("error: --out")
