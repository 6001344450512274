"""The table scripts of benchmarks/ compute what their tables say (on hand-made inputs).

``bench_compare.py`` (BENCHMARKS.md "Side by side") and ``safety_table.py`` (docs/safety.md
"Acceptance runs") turn measured files into the numbers the docs quote.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType
from typing import Any

import pandas as pd

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def _script(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _bench(wall_a: float) -> dict[str, Any]:
    scheme = {"median": {"wall_s": wall_a, "cpu_s": wall_a, "controller_s": 1.0,
                         "plant_observer_s": 0.1}}  # fmt: skip
    replay = {"fast_period_s": 2e-4, "whole_qp_period_s": 8e-4}
    return {
        "load_start": [0.5, 0.5, 0.5],
        "schemes": {s: scheme for s in "abc"},
        "reference": {s: replay for s in "abc"},
    }


def test_bench_compare_takes_the_median_of_each_set_and_the_ratio(tmp_path: Path) -> None:
    compare = _script("bench_compare")
    paths = []
    for name, wall in (("b1", 1.0), ("b2", 3.0), ("b3", 2.0), ("a1", 2.2), ("a2", 2.2)):
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(_bench(wall)))
        paths.append(str(path))
    out = compare.compare(
        [json.loads(Path(p).read_text()) for p in paths[:3]],
        [json.loads(Path(p).read_text()) for p in paths[3:]],
    )
    row = next(line for line in out.splitlines() if line.startswith("schemes a wall_s"))
    before, after, ratio = (float(x) for x in row.split()[-3:])
    assert (before, after) == (2.0, 2.2)  # medians of {1, 3, 2} and {2.2, 2.2}
    assert abs(ratio - 1.1) < 1e-3
    assert "cold start" not in out  # a section neither side ran is left out


def _summary_row(draw: int, distance: float, settling: float, status: str = "ok") -> dict:
    return {
        "run_id": f"a-{draw}", "index": draw, "grid_point": 0, "draw": draw, "scheme": "a",
        "seed": draw, "faults.comm.delay_periods": 2 if draw < 3 else 4, "status": status,
        "r_s_m": 3.0, "min_pair_distance_m": distance, "settling_time_s": settling,
        "rms_formation_error_m": 0.01 * (draw + 1), "max_tau_violation": 0.0,
        "max_velocity_violation": 0.0, "safety_backup_periods": 2, "safety_brake_periods": 1,
        "commitment_breaks": 0, "tube_exceedances": 0, "max_tube_error_m": 0.2,
        "qp_fallbacks": 0,
    }  # fmt: skip


def test_safety_table_counts_runs_below_r_s_per_grid_point(tmp_path: Path) -> None:
    safety_table = _script("safety_table")
    folder = tmp_path / "safety_delay"
    folder.mkdir()
    rows = [
        _summary_row(0, 4.1, 20.0),
        _summary_row(1, 2.9, float("nan")),  # below r_s, never settled
        _summary_row(2, 3.5, 30.0),
        _summary_row(3, 5.0, 25.0),
        _summary_row(4, float("nan"), float("nan"), status="missing"),  # not run yet
    ]
    pd.DataFrame(rows).to_csv(folder / "summary.csv", index=False)
    lines = safety_table.table([folder]).splitlines()
    assert len(lines) == 4  # header, rule, one row per delay
    cells = [[c.strip() for c in line.split("|")[1:-1]] for line in lines[2:]]
    delay2, delay4 = cells
    assert delay2[0] == "safety_delay / delay_periods 2 / (a)"
    assert delay2[1:7] == ["3", "0", "1", "2.90", "2", "25.0 / 30.0"]
    assert delay2[7] == "0.0200" and delay2[9] == "6 / 3"
    assert delay4[1:4] == ["1", "0", "0"]  # the missing run is not counted
