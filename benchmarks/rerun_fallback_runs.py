"""Run again, at this tree, every run of finished sweeps that had a QP fallback.

A change that only acts where a QP failed (docs/decisions.md "QP solver") leaves every
other run as it was, so a finished sweep is checked against it by running these runs
alone: each run's scenario is rebuilt from the sweep's own ``sweep.yaml``
(:meth:`auvdmpc.config.sweep.Sweep.scenario_for`) and simulated in this process, and its
closest pair and fallbacks are compared with the sweep's ``summary.csv``:

    python benchmarks/rerun_fallback_runs.py DIR [DIR ...]

Prints one line per run (closest pair and fallbacks before -> now, the relaxed solves,
settling before -> now, same or changed), then one line per sweep and a total with the
closest pair of all the runs again.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import pandas as pd

from auvdmpc.config.sweep import load_sweep
from auvdmpc.experiments.runner import simulate


def _same(before: Any, now: Any) -> bool:
    a, b = float(before), float(now)
    return a == b or (math.isnan(a) and math.isnan(b))


def rerun(folder: Path) -> tuple[int, int, float]:
    """(runs again, runs changed, closest pair of them [m]) of one finished sweep."""
    sweep = load_sweep(folder / "sweep.yaml")
    before = pd.read_csv(folder / "summary.csv").set_index("run_id")
    wanted = set(before.index[before["qp_fallbacks"] > 0])
    changed, closest = 0, math.inf
    for run in sweep.runs:
        if run.run_id not in wanted:
            continue
        now = simulate(sweep.scenario_for(run)).metrics
        old = before.loc[run.run_id]
        same = _same(old["min_pair_distance_m"], now["min_pair_distance_m"]) and _same(
            old["qp_fallbacks"], now["qp_fallbacks"]
        )
        changed += not same
        closest = min(closest, now["min_pair_distance_m"])
        print(
            f"{folder.name} draw {run.draw} ({run.scheme}): closest "
            f"{old['min_pair_distance_m']:.3f} -> {now['min_pair_distance_m']:.3f} m, fallbacks "
            f"{int(old['qp_fallbacks'])} -> {now['qp_fallbacks']}, relaxed solves "
            f"{now['qp_relaxed_solves']}, settling {old['settling_time_s']} -> "
            f"{now['settling_time_s']} s, {'same' if same else 'changed'}",
            flush=True,
        )
    print(f"{folder.name}: {len(wanted)} runs again, {changed} changed", flush=True)
    return len(wanted), changed, closest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path, help="finished sweep folders")
    args = parser.parse_args()
    for folder in args.folders:
        if not (folder / "sweep.yaml").is_file() or not (folder / "summary.csv").is_file():
            parser.error(f"{folder}: expected a finished sweep (sweep.yaml and summary.csv)")
    total = changed = 0
    closest = math.inf
    for folder in args.folders:
        n, c, d = rerun(folder)
        total, changed, closest = total + n, changed + c, min(closest, d)
    print(f"all: {total} runs again, {changed} changed, closest pair {closest:.3f} m")


if __name__ == "__main__":
    main()
