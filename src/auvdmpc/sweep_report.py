"""``summary.html`` of a sweep: rates, counts and distributions per scheme, self-contained.

Reads the summary table of :func:`auvdmpc.experiments.sweep.summary_table` only (one row per
run), never a result file or a controller (layer 5 of docs/architecture.md). The page holds
per scheme (and per collision-avoidance setting when the sweep varies it), side by side:
the collision-free rate (no pair ever closer than r_s, the safety distance of eq. (26)), the
number of runs that broke a bound of Section 4 (docs/decisions.md "Bounds"), the empirical CDFs
of the settling time, the steady formation error, the minimum pair distance and the QP solve
time, a table per grid point, and every failed or incomplete run with its reason. The figure
is a PNG embedded as base64 and the CSS is inline, so the file opens offline.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from auvdmpc import __version__
from auvdmpc.results import atomic_write_text

#: Resolution of the embedded figure [dots per inch].
DPI = 120

#: Longest failure or stop reason shown in the page (the table holds it whole).
MAX_REASON_CHARS = 300

#: Most rows listed per table of runs (failed, incomplete) and of grid points.
MAX_LISTED_ROWS = 200

#: (column, axis label, scale to the plotted unit) of the four distributions.
DISTRIBUTIONS = (
    ("settling_time_s", "settling time (error < 0.5 m) [s]", 1.0),
    ("rms_formation_error_m", "steady formation error (RMS, last half) [m]", 1.0),
    ("min_pair_distance_m", "minimum pair distance [m]", 1.0),
    ("qp_time_mean_s", "mean QP solve time per run [ms]", 1e3),
)

_CSP = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"

_CSS = """
body { font-family: system-ui, sans-serif; max-width: 1250px; margin: 2em auto;
       padding: 0 1em; line-height: 1.45; color: #1d1d1f; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }
th, td { border: 1px solid #c8c8cc; padding: 0.25em 0.6em; text-align: left;
         vertical-align: top; }
th { background: #f0f0f3; }
tr:nth-child(even) td { background: #fafafc; }
code { font-family: ui-monospace, monospace; font-size: 0.9em; }
figure img { max-width: 100%; border: 1px solid #e0e0e4; }
figcaption { font-size: 0.9em; color: #555; }
"""

_RESULT_STATUSES = ("ok", "incomplete")


def group_labels(table: pd.DataFrame) -> pd.Series:
    """Label of each run's group: ``scheme a``, or ``scheme a, CA off`` when CA varies."""
    labels = "scheme " + table["scheme"].astype(str)
    if "collision" in table.columns and table["collision"].nunique(dropna=False) > 1:
        ca = table["collision"].map({True: "CA on", False: "CA off"}).fillna("CA as base")
        labels = labels + ", " + ca
    return labels


def _with_results(table: pd.DataFrame) -> pd.Series:
    return table["status"].isin(_RESULT_STATUSES)


def _numeric(table: pd.DataFrame, column: str) -> pd.Series:
    if column not in table.columns:
        return pd.Series(np.nan, index=table.index, dtype=float)
    return pd.to_numeric(table[column], errors="coerce").astype(float)


def _true_count(series: pd.Series) -> int:
    return int(series.fillna(False).astype(bool).sum())


def group_statistics(table: pd.DataFrame) -> pd.DataFrame:
    """Per group (:func:`group_labels`): counts, rates and quantiles of the summary table.

    Rates and quantiles are over the runs with results (status ``ok`` or ``incomplete``):
    ``collision_free_rate`` is the fraction of them in which no pair came closer than r_s;
    ``bound_violations`` counts runs with a force bound or a velocity-command bound (24)
    exceeded; ``never_settled`` counts runs whose error never stayed below 0.5 m.
    """
    labels = group_labels(table)
    rows = []
    for label in dict.fromkeys(labels):
        group = table[labels == label]
        results = group[_with_results(group)]
        settling = _numeric(results, "settling_time_s")
        error = _numeric(results, "rms_formation_error_m")
        distance = _numeric(results, "min_pair_distance_m")
        solve = _numeric(results, "qp_time_mean_s")
        n = len(results)
        violated = results["tau_bound_violated"].fillna(False).astype(bool) | results[
            "velocity_bound_violated"
        ].fillna(False).astype(bool)
        rows.append(
            {
                "group": label,
                "runs": len(group),
                "with_results": n,
                "complete": int((group["status"] == "ok").sum()),
                "failed": int((group["status"] == "failed").sum()),
                "missing": int((group["status"] == "missing").sum()),
                "collision_free": _true_count(results["collision_free"]),
                "collision_free_rate": _true_count(results["collision_free"]) / n if n else np.nan,
                "bound_violations": int(violated.sum()),
                "qp_fallbacks": int(_numeric(results, "qp_fallbacks").sum()),
                "settling_median_s": settling.median(),
                "settling_p90_s": settling.quantile(0.9),
                "never_settled": int(settling.isna().sum()),
                "rms_error_median_m": error.median(),
                "rms_error_p90_m": error.quantile(0.9),
                "rms_error_max_m": error.max(),
                "min_distance_worst_m": distance.min(),
                "min_distance_median_m": distance.median(),
                "qp_time_median_ms": solve.median() * 1e3,
                "qp_time_p99_max_ms": _numeric(results, "qp_time_p99_s").max() * 1e3,
            }
        )
    return pd.DataFrame(rows)


def grid_statistics(table: pd.DataFrame, grid: Sequence[str]) -> pd.DataFrame:
    """Per grid point and group: runs, collision-free rate, median error and settling time."""
    labels = group_labels(table)
    rows = []
    for (point, label), group in table.groupby([table["grid_point"], labels], sort=True):
        results = group[_with_results(group)]
        n = len(results)
        row = {path: group[path].iloc[0] for path in grid if path in group.columns}
        row.update(
            {
                "group": label,
                "runs": len(group),
                "with_results": n,
                "collision_free_rate": _true_count(results["collision_free"]) / n if n else np.nan,
                "rms_error_median_m": _numeric(results, "rms_formation_error_m").median(),
                "settling_median_s": _numeric(results, "settling_time_s").median(),
                "grid_point": point,
            }
        )
        rows.append(row)
    return pd.DataFrame(rows)


def _ecdf_panel(
    ax: Axes, table: pd.DataFrame, column: str, label: str, scale: float, r_s: float | None
) -> None:
    labels = group_labels(table)
    colours = colormaps["tab10"]
    schemes = list(dict.fromkeys(table["scheme"]))
    plotted = False
    for group_label in dict.fromkeys(labels):
        group = table[labels == group_label]
        results = group[_with_results(group)]
        # one colour per scheme; collision avoidance off dashed
        colour = colours(schemes.index(group["scheme"].iloc[0]) % 10)
        collision = group["collision"].iloc[0] if "collision" in group.columns else None
        ca_off = collision is not None and not pd.isna(collision) and not bool(collision)
        style = "--" if ca_off else "-"
        values = _numeric(results, column).to_numpy() * scale
        finite = np.sort(values[np.isfinite(values)])
        if finite.size == 0:
            continue
        # The denominator counts every run with results, so runs without a value (never
        # settled) keep the curve below 1.
        fraction = np.arange(1, finite.size + 1) / values.size
        missing = values.size - finite.size
        note = f", {missing} without value" if missing else ""
        ax.step(
            np.concatenate([finite[:1], finite]),
            np.concatenate([[0.0], fraction]),
            where="post",
            color=colour,
            linestyle=style,
            label=f"{group_label} (n = {values.size}{note})",
        )
        plotted = True
    if column == "min_pair_distance_m" and r_s is not None:
        ax.axvline(r_s, color="black", linestyle="--", linewidth=1, label=f"r_s = {r_s:g} m")
    values = _numeric(table, column).to_numpy() * scale
    positive = values[np.isfinite(values) & (values > 0)]
    if positive.size and positive.max() > 100 * positive.min():
        ax.set_xscale("log")
    ax.set_xlabel(label)
    ax.set_ylabel("fraction of runs")
    ax.set_ylim(0.0, 1.02)
    ax.grid(True, alpha=0.3)
    if plotted:
        ax.legend(fontsize=7, loc="lower right")
    else:
        empty = "no run settled" if column == "settling_time_s" else "no values"
        ax.text(0.5, 0.5, empty, ha="center", va="center", transform=ax.transAxes)


def distribution_figure(table: pd.DataFrame) -> bytes:
    """PNG of the empirical CDFs of :data:`DISTRIBUTIONS`, one line per group."""
    fig = Figure(figsize=(11.0, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    r_s_values = _numeric(table, "r_s_m").dropna().unique()
    r_s = float(r_s_values[0]) if r_s_values.size == 1 else None
    for ax, (column, label, scale) in zip(fig.subplots(2, 2).ravel(), DISTRIBUTIONS, strict=True):
        _ecdf_panel(ax, table, column, label, scale, r_s)
    fig.suptitle("Empirical CDFs over the runs of the sweep, per scheme")
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI)
    return buffer.getvalue()


def _format_cell(value: object) -> str:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return "–"
    if isinstance(value, float | np.floating):
        return f"{value:.4g}"
    return str(value)


def _html_table(frame: pd.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in frame.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_format_cell(v))}</td>" for v in row) + "</tr>"
        for row in frame.itertuples(index=False)
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _percent(rate: float) -> str:
    return "–" if np.isnan(rate) else f"{100 * rate:.1f} %"


def _runs_listing(table: pd.DataFrame, status: str, reason_column: str) -> str:
    chosen = table[table["status"] == status]
    if chosen.empty:
        return f"<p>No {status} runs.</p>"
    columns = ["run_id", "scheme", "seed"]
    if status == "failed":
        columns.append("error_type")
    listing = chosen[columns].copy()
    reasons = chosen[reason_column].fillna("").astype(str)
    listing["reason"] = [
        text if len(text) <= MAX_REASON_CHARS else text[:MAX_REASON_CHARS] + " ..."
        for text in reasons
    ]
    note = ""
    if len(listing) > MAX_LISTED_ROWS:
        note = f"<p>First {MAX_LISTED_ROWS} of {len(listing)}; see summary.csv.</p>"
        listing = listing.head(MAX_LISTED_ROWS)
    return _html_table(listing) + note


def write_sweep_report(
    path: Path,
    table: pd.DataFrame,
    *,
    name: str,
    varied: Sequence[str],
    grid: Sequence[str],
) -> Path:
    """Write the self-contained ``summary.html`` of a sweep, atomically.

    Parameters
    ----------
    path
        Where to write it.
    table
        The summary table (one row per run, :func:`auvdmpc.experiments.sweep.summary_table`).
    name
        The sweep's name (the title).
    varied
        Field paths the sweep varies (listed in the header).
    grid
        Field paths of the grid (columns of the per-grid-point table).
    """
    if not isinstance(table, pd.DataFrame) or "status" not in table.columns:
        raise ValueError("table: expected the summary table of a sweep (with a status column)")
    stats = group_statistics(table)
    counts = table["status"].value_counts()
    shown = stats.copy()
    shown["collision_free_rate"] = [_percent(r) for r in stats["collision_free_rate"]]
    headline = "".join(
        f"<li><b>{html.escape(row.group)}</b>: collision-free {_percent(row.collision_free_rate)}"
        f" ({row.collision_free}/{row.with_results}), bound violations {row.bound_violations}, "
        f"median steady error {_format_cell(row.rms_error_median_m)} m</li>"
        for row in stats.itertuples(index=False)
    )
    png = base64.b64encode(distribution_figure(table)).decode("ascii")
    status_line = ", ".join(
        f"{status} {int(counts.get(status, 0))}"
        for status in ("ok", "incomplete", "failed", "missing")
    )
    varied_text = ", ".join(f"<code>{html.escape(p)}</code>" for p in varied) or "none"
    parts = [
        f"<h1>Sweep {html.escape(name)}</h1>",
        f"<p>{len(table)} runs: {status_line}. Varied: {varied_text}. "
        f"auvdmpc {html.escape(__version__)}. Every value is in <code>summary.csv</code> and "
        "<code>summary.parquet</code> (one row per run).</p>",
        f"<ul>{headline}</ul>",
        "<h2>Per scheme</h2>",
        "<p>Rates and quantiles are over the runs with results (complete or stopped early). "
        "Collision-free: no pair of AUVs ever closer than r_s. Bound violations: runs in "
        "which an applied force left [tau_min, tau_max] or a velocity command left the "
        "bounds (24) by more than 1e-6 of the smallest bound (schemes a and b; scheme c "
        "bounds the realised velocity softly).</p>",
        _html_table(shown),
        "<h2>Distributions</h2>",
        f'<figure><img alt="empirical CDFs per scheme" src="data:image/png;base64,{png}">'
        "<figcaption>Settling time: first time after which every AUV stays within 0.5 m of "
        "its slot (runs that never settle keep the curve below 1). Steady formation error: "
        "RMS position error over the last half of the run.</figcaption></figure>",
    ]
    if grid:
        per_point = grid_statistics(table, grid)
        per_point["collision_free_rate"] = [_percent(r) for r in per_point["collision_free_rate"]]
        note = ""
        if len(per_point) > MAX_LISTED_ROWS:
            note = f"<p>First {MAX_LISTED_ROWS} of {len(per_point)} rows.</p>"
            per_point = per_point.head(MAX_LISTED_ROWS)
        parts += ["<h2>Per grid point</h2>", _html_table(per_point), note]
    parts += [
        "<h2>Failed runs</h2>",
        _runs_listing(table, "failed", "failure"),
        "<h2>Runs that stopped early</h2>",
        _runs_listing(table, "incomplete", "reason")
        if "reason" in table.columns
        else "<p>No incomplete runs.</p>",
    ]
    page = (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f'<meta http-equiv="Content-Security-Policy" content="{_CSP}">\n'
        f"<title>Sweep {html.escape(name)}</title>\n<style>{_CSS}</style>\n</head>\n"
        f"<body>\n{''.join(parts)}\n</body>\n</html>\n"
    )
    return atomic_write_text(path, page)
