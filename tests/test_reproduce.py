"""``auvdmpc reproduce --quick``: the whole pipeline end to end on short runs."""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

from auvdmpc.cli import main
from auvdmpc.experiments.reproduce import RUNS, TIMING_FILE, TIMING_METHOD, _warm_run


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


def _table2(md: str) -> dict[str, dict[str, str]]:
    """The Table 2 analogue of report.md: scheme -> column -> cell."""
    section = md.split("## Computation time (Table 2 analogue)")[1].split("\n## ")[0]
    lines = [line for line in section.splitlines() if line.startswith("| ")]
    header = [cell.strip() for cell in lines[0].strip("|").split("|")]
    rows = [[cell.strip() for cell in line.strip("|").split("|")] for line in lines[1:]]
    return {row[0]: dict(zip(header, row, strict=True)) for row in rows}


def test_table2_is_timed_warm_and_says_so(reproduced: Path) -> None:
    """The Table 2 rows are the kept warm runs, and the method is printed with them."""
    md = (reproduced / "report.md").read_text(encoding="utf-8")
    table = _table2(md)
    assert TIMING_METHOD in md and "**Compilation and cache loading**" in md
    for scheme in ("a", "b", "c"):
        timing = json.loads((reproduced / "runs" / scheme / TIMING_FILE).read_text())
        assert set(timing) == {"first_run_wall_time_s", "warm_run_wall_time_s", "compilation_s"}
        metrics = json.loads((reproduced / "runs" / scheme / "metrics.json").read_text())
        assert timing["warm_run_wall_time_s"] == metrics["wall_time_s"]  # the kept run
        row = table[scheme]
        assert float(row["controller [s]"]) == pytest.approx(metrics["controller_time_s"], 1e-3)
        assert float(row["first run wall [s]"]) == pytest.approx(
            timing["first_run_wall_time_s"], 1e-3
        )


def test_table2_controller_times_are_within_2_of_a_warm_standalone_run() -> None:
    """The runs that fill Table 2 (:func:`_warm_run` in a worker process, as reproduce runs
    them) cost within a factor of 2 of a warm standalone run of the same scheme. A first
    run in a fresh worker counts numba's compilation or cache loading, many times the run.
    The two are timed in turns, a few seconds apart, so that a change of the machine's
    load hits both; each figure is the faster of its turns."""
    from auvdmpc import builtin_scenario, simulate
    from auvdmpc.config import scenario_to_yaml

    paper = builtin_scenario("paper")
    text = scenario_to_yaml(paper)
    with ProcessPoolExecutor(max_workers=1) as pool:
        for spec in RUNS[:3]:
            assert spec.timed and spec.scenario == "paper"
            simulate(paper, scheme=spec.scheme, duration=10.0)  # warm this process too
            table, alone = [], []
            for _ in range(3):
                run = pool.submit(_warm_run, spec, text, 40.0).result()
                table.append(run.metrics["controller_time_s"])
                alone += [
                    simulate(paper, scheme=spec.scheme, duration=40.0).metrics["controller_time_s"]
                    for _ in range(2)
                ]
            ratio = min(table) / min(alone)
            assert 0.5 <= ratio <= 2.0, (spec.name, ratio, table, alone)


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


def test_real_report_renders_in_headless_chromium(reproduced: Path, tmp_path: Path) -> None:
    """The report of real runs (not only the synthetic one) renders with no script error."""
    import os
    import subprocess

    from test_report import _chromium, check_layout_at_1280, parse

    browser = _chromium()
    if browser is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is required in CI (apt-get install -y chromium)")
        pytest.skip("chromium not installed (apt-get install -y chromium); CI runs this test")
    command = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--virtual-time-budget=10000",
        "--dump-dom",
        (reproduced / "report.html").as_uri(),
    ]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    body = next(attrs for tag, attrs, _ in parse(done.stdout).elements if tag == "body")
    assert "data-errors" not in body, body.get("data-errors")
    assert body.get("data-rendered") == "1"
    check_layout_at_1280(browser, reproduced / "report.html", tmp_path / "layout")
