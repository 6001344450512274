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
    ("safety_speed.py", ["--duration", "5", "--repeats", "1", "--schemes", "a"], "| (a) robust |"),
    (
        "unseen_cases.py",
        ["--draws", "1", "--duration", "2", "--cases", "paper-late", "remus"],
        "| remus (a) |",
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
