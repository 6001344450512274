"""Formation error and minimum distance against bits per second per vehicle.

Data in, figure out: a table with one row per run (a sweep's ``summary.csv``, or any
DataFrame) holding the metrics ``bit_rate_per_vehicle_bps``, ``rms_formation_error_m``
and ``min_pair_distance_m`` (docs/metrics.md), and optionally a column that groups the
runs (for instance the trigger threshold); one PNG (docs/communication.md "Figure").

    python -m auvdmpc.comm_figure results/bandwidth/summary.csv bandwidth.png \
        --group comm.trigger.threshold --point comm
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from auvdmpc.plots import _save

#: Columns the figure reads.
COLUMNS = ("bit_rate_per_vehicle_bps", "rms_formation_error_m", "min_pair_distance_m")


def bandwidth_figure(
    table: pd.DataFrame,
    path: str | Path,
    *,
    group: str | None = None,
    point: str | None = None,
    r_s: float = 3.0,
) -> Path:
    """Two panels over log bits per second per vehicle: the steady RMS formation error
    (median and range over the runs of each point) and the minimum pair distance (the
    worst run of each point, with r_s); one series per value of ``group``.

    The runs with one value of ``point`` (for instance the channel) form one point at
    their median bit rate; without it every run is a point of its own.

    Raises
    ------
    ValueError
        For a table without the columns of :data:`COLUMNS` (or ``group``), or empty.
    """
    if group is not None and group not in table.columns:
        table = _with_nested(table, group)
    keys = [c for c in (group, point) if c is not None]
    missing = [c for c in (*COLUMNS, *keys) if c not in table.columns]
    if missing or table.empty:
        raise ValueError(
            f"table: expected rows with columns {[*COLUMNS, *keys]}, missing {missing or 'rows'}"
        )
    fig = Figure(figsize=(10.0, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    err_ax, dist_ax = fig.subplots(1, 2)
    groups = [(None, table)] if group is None else list(table.groupby(group, sort=True))
    for value, rows in groups:
        by = rows.groupby(point, sort=False) if point else rows.groupby(rows.index)
        x = by["bit_rate_per_vehicle_bps"].median().to_numpy()
        order = np.argsort(x)
        err = by["rms_formation_error_m"]
        med = err.median().to_numpy()[order]
        lo, hi = err.min().to_numpy()[order], err.max().to_numpy()[order]
        label = None if group is None else f"{group.rsplit('.', 1)[-1]} = {value}"
        style = {"marker": "o", "linestyle": "-" if point else "none", "label": label}
        err_ax.errorbar(x[order], med, yerr=[med - lo, hi - med], capsize=3, **style)
        dist_ax.plot(x[order], by["min_pair_distance_m"].min().to_numpy()[order], **style)
    dist_ax.axhline(r_s, color="k", linestyle="--", linewidth=1, label=f"r_s = {r_s:g} m")
    for ax in (err_ax, dist_ax):
        ax.set_xscale("log")
        ax.set_xlabel("bits per second per vehicle")
        ax.grid(True, which="both", alpha=0.3)
    err_ax.set_yscale("log")
    err_ax.set_ylabel("steady RMS formation error [m]")
    dist_ax.set_ylabel("minimum pair distance [m]")
    dist_ax.legend(fontsize=8)
    if group is not None:
        err_ax.legend(fontsize=8)
    fig.suptitle("Formation over a limited link")
    return _save(fig, path)


def _with_nested(table: pd.DataFrame, path: str) -> pd.DataFrame:
    """``table`` with a column ``path`` read from inside a section-valued column.

    A sweep that varies a whole section (``grid: {comm: [{...}, ...]}``) has one column
    ``comm`` holding mappings (their Python text in ``summary.csv``); ``comm.trigger.threshold``
    is then the value at ``trigger.threshold`` in each (None where absent). Returned as it
    is when no column is a prefix of ``path``.
    """
    parents = [c for c in table.columns if isinstance(c, str) and path.startswith(c + ".")]
    if not parents:
        return table
    parent = max(parents, key=len)
    keys = path[len(parent) + 1 :].split(".")

    def lookup(value: object) -> object:
        if isinstance(value, str):
            try:
                value = ast.literal_eval(value)
            except (ValueError, SyntaxError):
                return None
        for key in keys:
            if not isinstance(value, dict):
                return None
            value = value.get(key)
        return value

    return table.assign(**{path: table[parent].map(lookup)})


def main(argv: list[str] | None = None) -> int:
    """``python -m auvdmpc.comm_figure TABLE.csv OUT.png [--group COLUMN] [--r-s M]``."""
    parser = argparse.ArgumentParser(prog="python -m auvdmpc.comm_figure")
    parser.add_argument("table", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--group", default=None)
    parser.add_argument("--point", default=None)
    parser.add_argument("--r-s", type=float, default=3.0)
    args = parser.parse_args(argv)
    try:
        table = pd.read_csv(args.table)
        out = bandwidth_figure(table, args.out, group=args.group, point=args.point, r_s=args.r_s)
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
