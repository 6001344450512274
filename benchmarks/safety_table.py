"""The acceptance table of docs/safety.md from finished sweeps (their summary.csv).

    python benchmarks/safety_table.py results/safety_fresh results/safety_delay ...

One markdown row per sweep folder, grid point and scheme: runs, how many came below r_s
(``min_pair_distance_m``, which the metrics compute from the logged positions ``eta``),
the closest pair, how many settled (< 0.5 m for good, ``settling_time_s``), the settling
median and maximum, the median RMS formation error, the largest bound violation and the
safety layer's counts. Runs that failed (an exception or an incomplete run) are counted
apart; a sweep still running (no summary.csv yet) is read from its run folders, and the
runs not made yet are left out (the row says how many were made).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from auvdmpc.config.sweep import load_sweep
from auvdmpc.experiments.sweep import summary_table

HEADER = (
    "| sweep / case / scheme | runs | failed | below r_s | min distance [m] | settled "
    "(< 0.5 m) | settling median / max [s] | RMS error, median [m] | max bound violation | "
    "backup / braking periods | commitment breaks | tube exceedances (max tube error) | "
    "QP fallbacks |"
)

#: Columns that are not the varied grid (everything else before ``status`` is).
_FIXED = ("run_id", "index", "grid_point", "draw", "scheme", "seed")


def _grid_columns(table: pd.DataFrame) -> list[str]:
    columns = list(table.columns)
    varied = columns[: columns.index("status")]
    return [c for c in varied if c not in _FIXED and table[c].nunique() > 1]


def _fmt(value: float, digits: int = 2) -> str:
    return "-" if math.isnan(value) else f"{value:.{digits}f}"


def _row(label: str, runs: pd.DataFrame) -> str:
    runs = runs[runs["status"] != "missing"]
    ok = runs[runs["status"] == "ok"]
    below = int((ok["min_pair_distance_m"] < ok["r_s_m"]).sum())
    settled = ok["settling_time_s"].dropna()
    bound = pd.concat([ok["max_tau_violation"], ok["max_velocity_violation"]]).max()
    counts = [
        f"{int(ok[c].sum())}" if c in ok else "-"
        for c in ("safety_backup_periods", "safety_brake_periods")
    ]
    breaks = int(ok["commitment_breaks"].sum()) if "commitment_breaks" in ok else 0
    tube = (
        f"{int(ok['tube_exceedances'].sum())} ({_fmt(ok['max_tube_error_m'].max())} m)"
        if "tube_exceedances" in ok
        else "-"
    )
    settling = f"{_fmt(settled.median(), 1)} / {_fmt(settled.max(), 1)}" if len(settled) else "-"
    return (
        f"| {label} | {len(ok)} | {len(runs) - len(ok)} | {below} | "
        f"{_fmt(ok['min_pair_distance_m'].min())} | {len(settled)} | {settling} | "
        f"{_fmt(ok['rms_formation_error_m'].median(), 4)} | {bound:.1e} | "
        f"{counts[0]} / {counts[1]} | {breaks} | {tube} | {int(ok['qp_fallbacks'].sum())} |"
    )


def table(folders: Sequence[Path]) -> str:
    """The markdown table of every sweep folder's summary.csv."""
    lines = [HEADER, "|" + "---|" * (HEADER.count("|") - 1)]
    for folder in folders:
        csv = folder / "summary.csv"
        summary = (
            pd.read_csv(csv)
            if csv.exists()
            else summary_table(load_sweep(folder / "sweep.yaml"), folder)
        )
        grid = _grid_columns(summary)
        keys = [*grid, "scheme"]
        for values, runs in summary.groupby(keys, sort=True):
            parts = values if isinstance(values, tuple) else (values,)
            case = ", ".join(f"{k.split('.')[-1]} {v}" for k, v in zip(grid, parts, strict=False))
            label = " / ".join(p for p in (folder.name, case, f"({parts[-1]})") if p)
            lines.append(_row(label, runs))
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path, help="sweep output folders (--out)")
    args = parser.parse_args(argv)
    print(table(args.folders))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
