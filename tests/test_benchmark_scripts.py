"""The scripts of benchmarks/ still run: each one on a tiny problem, in a fresh process.

They reach into internals (kernel signatures, bank fields) that a refactor can change
without any library test noticing. Only that they run and print their table is checked:
no timing is asserted. Left out: ``optimisations.py`` (two trees, 600 s closed loops)
and ``sweep_bench.py`` (a Dask cluster), whose long runs belong in benchmarks; ``run.py``
is ``auvdmpc bench``, smoke-tested in tests/test_bench.py.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"

CASES = [
    ("plant_bench.py", ["--seconds", "0.02"], "fleet steps/s"),
    ("profile_closed_loop.py", ["--duration", "5"], "OuterLoop.solve"),
    ("profile_closed_loop.py", ["--duration", "5", "--only", "InnerLoop.solve"], "InnerLoop"),
    ("replay_plant_observers.py", ["--duration", "5", "--repeats", "1"], "observer bank, replayed"),
    ("proximity_bench.py", [], "N=4:"),
    ("daqp_stops.py", ["--duration", "10"], "stopped QPs on 4 seeds, 10 s each"),
    ("safety_speed.py", ["--duration", "5", "--repeats", "1", "--schemes", "a"], "| (a) robust |"),
    (
        "unseen_cases.py",
        ["--draws", "1", "--duration", "2", "--cases", "paper-late", "remus"],
        "| remus (a) |",
    ),
    (
        "random_configurations.py",
        ["--runs", "3", "--duration", "2", "--links", "acoustic", "faults"],
        "3 configurations: 3 ran, 0 refused, 0 raised, 0 below r_s",
    ),
    # against this same interpreter: only that both sides run and the table comes out
    (
        "side_by_side.py",
        [sys.executable, "--duration", "5", "--repeats", "1", "--schemes", "a"],
        "| (a) cpu |",
    ),
]


@pytest.mark.parametrize(("script", "args", "expected"), CASES, ids=[c[0] for c in CASES])
def test_benchmark_script_runs_and_prints_its_table(
    script: str, args: list[str], expected: str
) -> None:
    proc = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert expected in proc.stdout


def test_rerun_fallback_runs_reruns_exactly_the_runs_with_a_fallback(tmp_path: Path) -> None:
    """Of a finished two-run sweep whose summary says one run fell back (the summary is
    edited to say so), only that run is simulated again; its closest pair is then the
    run's own, not the edited one, so it is reported as changed."""
    import pandas as pd

    from auvdmpc.config.sweep import sweep_from_mapping
    from auvdmpc.experiments.sweep import run_sweep_serial

    sweep = sweep_from_mapping(
        {"name": "tiny", "base": "paper", "schemes": ["a"], "duration": 2.0,
         "random": {"count": 2, "seed": 5}, "keep_results": False}
    )  # fmt: skip
    out = tmp_path / "tiny"
    run_sweep_serial(sweep, out)
    summary = pd.read_csv(out / "summary.csv")
    summary.loc[0, "qp_fallbacks"] = 1
    summary.loc[0, "min_pair_distance_m"] = 1.0
    summary.to_csv(out / "summary.csv", index=False)
    proc = subprocess.run(
        [sys.executable, str(BENCHMARKS / "rerun_fallback_runs.py"), str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = [line for line in proc.stdout.splitlines() if line.startswith("tiny draw")]
    assert len(lines) == 1 and lines[0].endswith("changed")
    assert f"draw {summary.loc[0, 'draw']} " in lines[0]
    assert "all: 1 runs again, 1 changed" in proc.stdout
