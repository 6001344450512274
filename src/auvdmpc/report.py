"""The reproduction report: ``report.md`` and a self-contained ``report.html``.

:func:`write_report` renders a :class:`ReportInputs` twice from the same Markdown: once
as ``report.md`` (figures linked by relative path) and once as ``report.html``, in which
the figures are embedded as base64 PNG, the CSS is inline, and an interactive 3-D view of
the trajectories (plotly, with plotly.js inline) is added, so the file opens offline.
A Content-Security-Policy forbids every external request; a small inline script records
script errors and blocked requests in ``document.body.dataset.errors`` and sets
``document.body.dataset.rendered = "1"`` once plotly has drawn, so a headless browser can
check the page.

The report opens with a summary (the verdicts of the claims, the headline figures of every
run: settling time, steady error, minimum distance, collision-free seeds, speed) and a table
of contents; the details follow. In the HTML every table sits in a box as wide as the page
whose cells wrap, so no table makes the page scroll sideways.

The report reads result Datasets and metric dicts only, never a controller (layer 5 of
docs/architecture.md).
"""

from __future__ import annotations

import base64
import html
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
import plotly.colors
import plotly.graph_objects as go
import plotly.io as pio
import xarray as xr
from markdown_it import MarkdownIt

from auvdmpc import __version__
from auvdmpc.paper import PAPER_RUN_TIME_S
from auvdmpc.results import atomic_write_text

__all__ = [
    "CA_SCHEME_KEYS",
    "MAX_TRACE_POINTS",
    "PAPER_RUN_TIME_S",
    "ReportInputs",
    "RunArtifacts",
    "trajectory_figure",
    "write_report",
]

#: Header of the column of the paper's MATLAB run times in the Table 2 analogue.
PAPER_COLUMN = "paper MATLAB [s]"
#: Columns of :attr:`ReportInputs.timing_table` that the summary's speed line reads.
SIMULATED_COLUMN = "simulated [s]"
WALL_COLUMN = "wall [s]"

#: The reproduction's introduction (the default of :attr:`ReportInputs.intro`).
PAPER_INTRO = (
    'Reproduction of Zhang, Yan, Zhou and Yue, "Distributed Dual Closed-Loop Model '
    "Predictive Formation Control for Collision-Free Multi-AUV System Subject to Compound "
    'Disturbances", J. Mar. Sci. Eng. 2023, 11(10), 1897 (doi 10.3390/jmse11101897).'
)

#: Keys of each per-scheme entry of :attr:`ReportInputs.ca_check` ``["schemes"]``.
CA_SCHEME_KEYS = (
    "seeds_below_r_s_without",
    "seeds_below_r_s_with",
    "worst_min_distance_without_m",
    "worst_min_distance_with_m",
)

#: Most samples per trace of the interactive 3-D view (longer runs are strided).
MAX_TRACE_POINTS = 1500

# Colour per AUV (plotly's D3 is matplotlib's tab10, as in auvdmpc.plots), dash per run.
_AUV_COLOURS = plotly.colors.qualitative.D3
_RUN_DASHES = ("solid", "dash", "dot", "longdash", "dashdot", "longdashdot")

_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".svg": "image/svg+xml"}

# Only inline scripts and styles and data: images may load: no request leaves the page.
_CSP = (
    "default-src 'none'; img-src data:; style-src 'unsafe-inline'; "
    "script-src 'unsafe-inline'; font-src data:"
)

# Installed before any other script, so errors of plotly.js are caught as well.
_ERROR_COLLECTOR = """<script>
(function () {
  var errors = [];
  function record(message) {
    errors.push(String(message));
    document.body.dataset.errors = errors.join(" | ");
  }
  window.onerror = function (message, source, line) {
    record(message + " (" + source + ":" + line + ")");
  };
  window.addEventListener("unhandledrejection", function (event) {
    record("unhandled rejection: " + event.reason);
  });
  document.addEventListener("securitypolicyviolation", function (event) {
    record("blocked " + event.blockedURI + " (" + event.violatedDirective + ")");
  });
})();
</script>"""

_CSS = """
body { font-family: system-ui, sans-serif; max-width: 1250px; margin: 2em auto;
       padding: 0 1em; line-height: 1.45; color: #1d1d1f; }
.table-wrap { max-width: 100%; overflow-x: auto; margin: 0.8em 0; }
table { border-collapse: collapse; font-size: 0.9em; max-width: 100%; }
th, td { border: 1px solid #c8c8cc; padding: 0.25em 0.6em; text-align: left;
         vertical-align: top; overflow-wrap: anywhere; }
nav.toc { background: #f6f6f8; padding: 0.4em 1.2em; border: 1px solid #e0e0e4; }
nav.toc ol { margin: 0.3em 0; columns: 2; }
th { background: #f0f0f3; }
tr:nth-child(even) td { background: #fafafc; }
code, pre { font-family: ui-monospace, monospace; font-size: 0.9em; }
pre { background: #f6f6f8; padding: 0.8em; overflow-x: auto; }
details summary { cursor: pointer; font-weight: 600; }
figure { margin: 1.2em 0; }
figure img { max-width: 100%; border: 1px solid #e0e0e4; }
figcaption { font-size: 0.9em; color: #555; }
"""


def _check_relative(argument: str, value: object, inside: bool = True) -> str:
    """A relative POSIX-style path: inside the report directory, or (``inside`` False) a
    link that may lead out of it with ``..`` (a result folder beside the report's)."""
    if not isinstance(value, str) or not value:
        raise ValueError(f"{argument}: expected a non-empty relative path, got {value!r}")
    path = PurePosixPath(value)
    if path.is_absolute() or (inside and ".." in path.parts) or re.match(r"^[A-Za-z]:", value):
        where = "inside the report directory" if inside else "relative to the report directory"
        raise ValueError(f"{argument}: expected a path {where}, got {value!r}")
    return value


@dataclass(frozen=True)
class RunArtifacts:
    """One run as the report shows it."""

    label: str
    """Display name, the column heading of the run in every table."""
    dataset: xr.Dataset
    """The run's result Dataset (docs/results.md)."""
    metrics: Mapping[str, Any]
    """The run's metrics (``metrics.json``); nested mappings are flattened as ``a.b``."""
    result_path: str
    """Path of the run's ``result.nc``, relative to the report directory (a link)."""
    metrics_path: str
    """Path of the run's ``metrics.json``, relative to the report directory (a link)."""

    def __post_init__(self) -> None:
        if not isinstance(self.label, str) or not self.label.strip():
            raise ValueError(f"label: expected a non-empty string, got {self.label!r}")
        if not isinstance(self.dataset, xr.Dataset):
            raise ValueError(
                f"dataset: expected an xarray.Dataset, got {type(self.dataset).__name__}"
            )
        if not isinstance(self.metrics, Mapping):
            raise ValueError(f"metrics: expected a mapping, got {type(self.metrics).__name__}")
        _check_relative("result_path", self.result_path, inside=False)
        _check_relative("metrics_path", self.metrics_path, inside=False)


@dataclass(frozen=True)
class ReportInputs:
    """Everything :func:`write_report` puts into the report (results and metrics only)."""

    title: str
    """Title of the report (first heading and HTML title)."""
    scenario_yaml: str
    """The scenario used, as YAML text (shown collapsed)."""
    runs: Mapping[str, RunArtifacts]
    """Run id -> run; one column per run in the metrics table, in this order."""
    observer_table: Sequence[Mapping[str, Any]] = ()
    """Rows of the observer comparison (Figure 4): one dict per observer (and AUV)."""
    timing_table: Sequence[Mapping[str, Any]] = ()
    """Rows of the Table 2 analogue, one dict per scheme with a ``"scheme"`` key (a, b or c),
    e.g. simulated time, wall time, controller time, QP count, mean and p99 solve time; the
    paper's MATLAB run time (:data:`PAPER_RUN_TIME_S`) is added beside them
    (:data:`PAPER_COLUMN`) unless the rows carry it."""
    timing_note: str = ""
    """Markdown under the Table 2 analogue: how the runs were timed, compilation time."""
    ca_check: Mapping[str, Any] | None = None
    """Collision-avoidance check over random seeds, or None: ``{"n_seeds": int,
    "duration": float [s], "r_s": float [m] (optional), "schemes": {scheme: {key: value}}}``
    with the keys :data:`CA_SCHEME_KEYS` (seeds with a pair closer than r_s without and
    with collision avoidance, worst minimum pair distance without and with it [m])."""
    claims: Sequence[tuple[str, str, str]] = ()
    """Comparison with the paper's claims: ``(claim, what we measured, verdict)``."""
    figures: Sequence[tuple[str, str]] = ()
    """``(title, path relative to the report directory)`` of every figure, in order."""
    notes: Sequence[str] = ()
    """Free notes, each a Markdown string (e.g. the decisions of docs/decisions.md)."""
    intro: str = PAPER_INTRO
    """The paragraph under the title (plain text); the version of auvdmpc is added."""

    def __post_init__(self) -> None:
        if not isinstance(self.title, str) or not self.title.strip():
            raise ValueError(f"title: expected a non-empty string, got {self.title!r}")
        for name in ("timing_note", "intro"):
            if not isinstance(getattr(self, name), str):
                raise ValueError(
                    f"{name}: expected a string, got {type(getattr(self, name)).__name__}"
                )
        if not isinstance(self.scenario_yaml, str):
            raise ValueError(
                f"scenario_yaml: expected YAML text, got {type(self.scenario_yaml).__name__}"
            )
        if not isinstance(self.runs, Mapping) or not self.runs:
            raise ValueError(
                "runs: expected a non-empty mapping id -> RunArtifacts, got "
                f"{type(self.runs).__name__} of length {len(self.runs) if self.runs else 0}"
            )
        for key, run in self.runs.items():
            if not isinstance(run, RunArtifacts):
                raise ValueError(f"runs[{key!r}]: expected RunArtifacts, got {type(run).__name__}")
        for name in ("observer_table", "timing_table"):
            for n, row in enumerate(getattr(self, name)):
                if not isinstance(row, Mapping):
                    raise ValueError(f"{name}[{n}]: expected a dict, got {type(row).__name__}")
        if self.ca_check is not None:
            _check_ca(self.ca_check)
        for n, claim in enumerate(self.claims):
            if len(claim) != 3 or not all(isinstance(part, str) for part in claim):
                raise ValueError(
                    f"claims[{n}]: expected (claim, measured, verdict) strings, got {claim!r}"
                )
        for n, figure in enumerate(self.figures):
            if len(figure) != 2 or not isinstance(figure[0], str):
                raise ValueError(f"figures[{n}]: expected (title, relative path), got {figure!r}")
            _check_relative(f"figures[{n}]", figure[1])
        for n, note in enumerate(self.notes):
            if not isinstance(note, str):
                raise ValueError(
                    f"notes[{n}]: expected a Markdown string, got {type(note).__name__}"
                )


def _check_ca(ca: Mapping[str, Any]) -> None:
    """Validate the structure of :attr:`ReportInputs.ca_check`."""
    if not isinstance(ca, Mapping):
        raise ValueError(f"ca_check: expected a dict or None, got {type(ca).__name__}")
    for key in ("n_seeds", "duration", "schemes"):
        if key not in ca:
            raise ValueError(f"ca_check: key {key!r} missing; expected n_seeds, duration, schemes")
    schemes = ca["schemes"]
    if not isinstance(schemes, Mapping) or not schemes:
        raise ValueError(
            f"ca_check['schemes']: expected a non-empty dict per scheme, got {schemes!r}"
        )
    for scheme, entry in schemes.items():
        missing = [key for key in CA_SCHEME_KEYS if key not in entry]
        if missing:
            raise ValueError(f"ca_check['schemes'][{scheme!r}]: keys {missing} missing")


def _format(value: Any) -> str:
    """A table cell for a metric value: 4 significant digits, '—' for missing."""
    if value is None:
        return "—"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        number = float(value)
        return f"{number:.4g}" if math.isfinite(number) else str(number)
    if isinstance(value, np.ndarray):
        return _format(value.tolist())
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_format(item) for item in value) + "]"
    return str(value)


_MD_SPECIAL = re.compile(r"([\\`*|<])")


def _md_text(text: str) -> str:
    """Caller text made literal inside a Markdown table cell (one line)."""
    return _MD_SPECIAL.sub(r"\\\1", str(text)).replace("\n", " ")


def _md_code(text: str) -> str:
    """Inline code span holding ``text`` literally (table-safe)."""
    longest = max((len(run) for run in re.findall(r"`+", text)), default=0)
    fence = "`" * (longest + 1)
    # Inside a table cell a pipe in a code span is escaped like anywhere else (GFM).
    escaped = text.replace("|", "\\|")
    return f"{fence}{escaped}{fence}"


def _md_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub-flavoured Markdown table from already-escaped cells."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines.extend("| " + " | ".join(row) + " |" for row in rows)
    return "\n".join(lines)


def _flatten(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested metric mappings as one level with dotted names, in order."""
    flat: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(_flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def _dict_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """A table whose columns are the union of the rows' keys, in first-seen order."""
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(str(key) for key in row))
    body = [[_md_text(_format(row.get(column))) for column in columns] for row in rows]
    return _md_table([_md_text(column) for column in columns], body)


@dataclass(frozen=True)
class _Section:
    """A piece of the report: Markdown, and HTML when it is not rendered from the Markdown."""

    markdown: str
    html: str | None = None


def _runs_section(inputs: ReportInputs) -> _Section:
    rows = []
    for run in inputs.runs.values():
        attrs = run.dataset.attrs
        ca = attrs.get("collision_avoidance")
        rows.append(
            [
                _md_text(run.label),
                _md_text(str(attrs.get("scheme", "—"))),
                _md_text(_format(attrs.get("seed"))),
                "—" if ca is None else ("on" if int(ca) else "off"),
                "yes" if int(attrs.get("complete", 1)) else "no",
                _md_text(str(attrs.get("reason", "")) or "—"),
                f"[result.nc]({run.result_path})",
                f"[metrics.json]({run.metrics_path})",
            ]
        )
    headers = ["run", "scheme", "seed", "collision avoidance", "complete", "reason"]
    table = _md_table([*headers, "result", "metrics"], rows)
    return _Section(f"## Runs\n\n{table}\n")


def _scenario_section(scenario_yaml: str) -> _Section:
    longest = max((len(run) for run in re.findall(r"`+", scenario_yaml)), default=0)
    fence = "`" * max(3, longest + 1)
    summary = "Scenario (YAML, click to expand)"
    markdown = (
        f"## Scenario\n\n<details><summary>{summary}</summary>\n\n"
        f"{fence}yaml\n{scenario_yaml.rstrip()}\n{fence}\n\n</details>\n"
    )
    page = (
        f"<h2>Scenario</h2>\n<details><summary>{summary}</summary>\n"
        f'<pre><code class="language-yaml">{html.escape(scenario_yaml.rstrip())}</code></pre>\n'
        "</details>\n"
    )
    return _Section(markdown, page)


def _metrics_section(inputs: ReportInputs) -> _Section:
    flat = [_flatten(run.metrics) for run in inputs.runs.values()]
    names: dict[str, None] = {}
    for metrics in flat:
        names.update(dict.fromkeys(metrics))
    rows = [[_md_code(name)] + [_md_text(_format(m.get(name))) for m in flat] for name in names]
    headers = ["metric"] + [_md_text(run.label) for run in inputs.runs.values()]
    text = (
        "## Metrics of every run\n\nDefinitions: docs/metrics.md. '—': not defined for the run.\n\n"
    )
    return _Section(text + _md_table(headers, rows) + "\n")


def _observer_section(rows: Sequence[Mapping[str, Any]]) -> _Section:
    return _Section("## Observer comparison (Figure 4)\n\n" + _dict_table(rows) + "\n")


def _timing_section(rows: Sequence[Mapping[str, Any]], note: str) -> _Section:
    text = (
        "## Computation time (Table 2 analogue)\n\n"
        "Our times are measured on this machine (Python); the paper's are MATLAB run times "
        "for 600 s of simulation (Table 2), shown for reference, not copied.\n\n"
    )
    # the paper's column once: rows from reproduce carry it already
    with_paper = [
        row
        if PAPER_COLUMN in row
        else {**row, PAPER_COLUMN: PAPER_RUN_TIME_S.get(str(row.get("scheme")))}
        for row in rows
    ]
    after = f"\n{note.strip()}\n" if note.strip() else ""
    return _Section(text + _dict_table(with_paper) + "\n" + after)


def _ca_section(ca: Mapping[str, Any]) -> _Section:
    text = "## Collision avoidance over random seeds\n\n"
    r_s = f"{float(ca['r_s']):g} m" if "r_s" in ca else "r_s"
    headers = [
        "scheme",
        f"seeds below {r_s} without CA",
        f"seeds below {r_s} with CA",
        "worst min. distance without CA [m]",
        "worst min. distance with CA [m]",
    ]
    rows = [
        [_md_text(str(scheme))] + [_md_text(_format(entry[key])) for key in CA_SCHEME_KEYS]
        for scheme, entry in ca["schemes"].items()
    ]
    failed = [str(s) for s, e in ca["schemes"].items() if int(e["seeds_below_r_s_with"]) > 0]
    seeds = f"{_format(ca['n_seeds'])} seeds of {_format(ca['duration'])} s"
    if failed:
        verdict = "**Verdict: collision avoidance failed** " + _md_text(
            f"in scheme(s) {', '.join(failed)}: some seed came closer than {r_s} with the "
            f"constraints ({seeds})."
        )
    else:
        verdict = "**Verdict: collision avoidance held**: " + _md_text(
            f"with the constraints no pair came closer than {r_s} in any seed or scheme ({seeds})."
        )
    return _Section(f"{text}{_md_table(headers, rows)}\n\n{verdict}\n")


def _claims_section(claims: Sequence[tuple[str, str, str]]) -> _Section:
    text = "## Comparison with the paper's claims\n\n"
    rows = [[_md_text(part) for part in claim] for claim in claims]
    return _Section(text + _md_table(["claim", "what we measured", "verdict"], rows) + "\n")


def _notes_section(notes: Sequence[str]) -> _Section:
    return _Section("## Notes\n\n" + "\n\n".join(note.strip() for note in notes) + "\n")


def _settling(value: Any) -> str:
    """A settling time; 'never' when the run did not settle (None or NaN)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "never"
    return _format(value)


def _headline_rows(inputs: ReportInputs) -> list[list[str]]:
    """Per run: complete, settling time, steady error, minimum pair distance against r_s."""
    rows = []
    for run in inputs.runs.values():
        m, attrs = run.metrics, run.dataset.attrs
        distance = m.get("min_pair_distance_m")
        r_s = attrs.get("r_s")
        closest = _format(distance)
        if distance is not None and r_s is not None:
            below = float(distance) < float(r_s)
            closest += f" ({'below' if below else 'above'} r_s = {float(r_s):g})"
        rows.append(
            [
                _md_text(run.label),
                "yes" if m.get("complete", True) else "no",
                _md_text(_settling(m.get("settling_time_s"))),
                _md_text(_format(m.get("rms_formation_error_m"))),
                _md_text(closest),
            ]
        )
    return rows


def _collision_free_line(ca: Mapping[str, Any] | None) -> str:
    """Seeds of the collision-avoidance check in which no pair came closer than r_s."""
    if ca is None:
        return ""
    n = int(ca["n_seeds"])
    free = [
        f"({scheme}) {n - int(e['seeds_below_r_s_with'])}/{n} with collision avoidance, "
        f"{n - int(e['seeds_below_r_s_without'])}/{n} without"
        for scheme, e in ca["schemes"].items()
    ]
    return (
        f"**Collision-free seeds** ({n} random initial conditions, "
        f"{_format(ca['duration'])} s each): " + _md_text("; ".join(free)) + ".\n\n"
    )


def _speed_line(inputs: ReportInputs) -> str:
    """Wall time per simulated time: the Table 2 rows if any, else each run's own."""
    parts = []
    if inputs.timing_table:
        for row in inputs.timing_table:
            simulated, wall = row.get(SIMULATED_COLUMN), row.get(WALL_COLUMN)
            if simulated is None or not wall:
                continue
            paper = PAPER_RUN_TIME_S.get(str(row.get("scheme")))
            beside = f"; paper's MATLAB {paper:g} s for 600 s" if paper is not None else ""
            parts.append(
                f"({row.get('scheme')}) {_format(simulated)} s simulated in {_format(wall)} s "
                f"(real-time factor {float(simulated) / float(wall):.0f}{beside})"
            )
        how = "the Table 2 runs, timed as said under the table"
    else:
        for run in inputs.runs.values():
            simulated, wall = run.metrics.get("duration_s"), run.metrics.get("wall_time_s")
            if simulated is None or not wall:
                continue
            parts.append(
                f"{run.label}: {_format(simulated)} s simulated in {_format(wall)} s "
                f"(real-time factor {float(simulated) / float(wall):.0f})"
            )
        how = (
            "wall time of each closed loop; a run that was the first in its process "
            "includes numba's compilation"
        )
    if not parts:
        return ""
    return f"**Speed** ({how}): " + _md_text("; ".join(parts)) + ".\n"


def summary_section(inputs: ReportInputs) -> _Section:
    """The summary the report opens with: verdicts, headline figures, collisions, speed.

    The verdicts are those of :attr:`ReportInputs.claims`; the headline figures of each run
    are ``settling_time_s``, ``rms_formation_error_m`` (the steady error: RMS over the last
    half) and ``min_pair_distance_m`` against r_s (docs/metrics.md); the collision-free
    seeds come from :attr:`ReportInputs.ca_check`, the speed from the Table 2 rows (or each
    run's wall time).
    """
    parts = ["## Summary\n"]
    if inputs.claims:
        held = sum(verdict.startswith("holds") for _, _, verdict in inputs.claims)
        rows = [
            [_md_text(claim), f"**{_md_text(verdict)}**"] for claim, _, verdict in inputs.claims
        ]
        parts.append(
            f"**The paper's claims**: {held} of {len(inputs.claims)} hold here (what was "
            'measured: "Comparison with the paper\'s claims" below).\n\n'
            + _md_table(["claim", "verdict"], rows)
            + "\n"
        )
    headers = [
        "run",
        "complete",
        "settling time [s]",
        "steady error (RMS) [m]",
        "min. distance [m]",
    ]
    parts.append(
        "**Headline figures** (docs/metrics.md): settling: every position error below 0.5 m "
        "for good; steady error: RMS over the last half of the run.\n\n"
        + _md_table(headers, _headline_rows(inputs))
        + "\n"
    )
    parts.append(_collision_free_line(inputs.ca_check) + _speed_line(inputs))
    return _Section("\n".join(part for part in parts if part))


def _figure_sections(out_dir: Path, figures: Sequence[tuple[str, str]]) -> list[_Section]:
    sections = [_Section("## Figures\n")]
    for n, (title, relative) in enumerate(figures):
        file = out_dir / relative
        if not file.is_file():
            raise ValueError(f"figures[{n}]: {relative!r} is not a file in the report directory")
        mime = _MIME.get(file.suffix.lower())
        if mime is None:
            raise ValueError(
                f"figures[{n}]: {relative!r} has suffix {file.suffix!r}, expected {list(_MIME)}"
            )
        data = base64.b64encode(file.read_bytes()).decode("ascii")
        heading = html.escape(title)
        page = (
            f'<h3>{heading}</h3>\n<figure><img src="data:{mime};base64,{data}" '
            f'alt="{heading}"><figcaption>{heading} ({html.escape(relative)})</figcaption>'
            "</figure>\n"
        )
        sections.append(
            _Section(f"### {_md_text(title)}\n\n![{_md_text(title)}]({relative})\n", page)
        )
    return sections


def _strided(n: int) -> slice:
    """Every k-th sample so a trace holds at most :data:`MAX_TRACE_POINTS`, plus the last."""
    return slice(None, None, max(1, math.ceil(n / MAX_TRACE_POINTS)))


def trajectory_figure(runs: Mapping[str, RunArtifacts]) -> go.Figure:
    """Interactive 3-D trajectories: one trace per AUV per run, a run selector, the reference.

    Traces of one run share a legend group (click the group title to hide the run) and a
    dash pattern; an AUV has the same colour in every run (and in the PNG figures, whose
    matplotlib tab10 palette is plotly's D3); the dropdown shows one run or all.
    """
    fig = go.Figure()
    owners: list[int] = []
    for n, run in enumerate(runs.values()):
        ds = run.dataset
        eta = ds["eta"].values
        keep = _strided(eta.shape[0])
        for i, auv in enumerate(ds["auv"].values):
            path = np.vstack([eta[keep, i, :3], eta[-1:, i, :3]])
            fig.add_trace(
                go.Scatter3d(
                    x=path[:, 0],
                    y=path[:, 1],
                    z=path[:, 2],
                    mode="lines",
                    name=f"AUV{auv}",
                    legendgroup=run.label,
                    legendgrouptitle_text=run.label,
                    line={
                        "width": 4,
                        "color": _AUV_COLOURS[i % len(_AUV_COLOURS)],
                        "dash": _RUN_DASHES[n % len(_RUN_DASHES)],
                    },
                )
            )
            owners.append(n)
    first = next(iter(runs.values())).dataset
    if "eta_ref" in first:
        ref = first["eta_ref"].values[_strided(first.sizes["time"])]
        fig.add_trace(
            go.Scatter3d(
                x=ref[:, 0],
                y=ref[:, 1],
                z=ref[:, 2],
                mode="lines",
                name="reference (eq. 66)",
                legendgroup="reference",
                line={"width": 2, "dash": "dash", "color": "black"},
            )
        )
        owners.append(-1)
    buttons = [
        {"label": "all runs", "method": "update", "args": [{"visible": [True] * len(owners)}]}
    ]
    for n, run in enumerate(runs.values()):
        visible = [owner in (n, -1) for owner in owners]
        buttons.append({"label": run.label, "method": "update", "args": [{"visible": visible}]})
    fig.update_layout(
        title="3-D trajectories of every run (drag to rotate)",
        height=650,
        margin={"l": 0, "r": 0, "t": 50, "b": 0},
        scene={
            "xaxis_title": "x [m]",
            "yaxis_title": "y [m]",
            "zaxis_title": "z [m] (NED)",
            "aspectmode": "data",
        },
        updatemenus=[{"buttons": buttons, "x": 0.0, "y": 1.0, "xanchor": "left", "yanchor": "top"}],
        legend={"groupclick": "togglegroup"},
    )
    return fig


def _interactive_section(runs: Mapping[str, RunArtifacts]) -> _Section:
    heading = "## Interactive 3-D view\n\n"
    markdown = (
        heading + "report.html holds an interactive 3-D view of these trajectories: one trace "
        "per AUV per run, selectable by run (dropdown) or legend group.\n"
    )
    plot = pio.to_html(
        trajectory_figure(runs),
        include_plotlyjs=True,
        full_html=False,
        config={"displaylogo": False, "responsive": True},
        post_script='document.body.dataset.rendered = "1";',
    )
    return _Section(markdown, f"<h2>Interactive 3-D view</h2>\n{plot}\n")


def _header_section(inputs: ReportInputs) -> _Section:
    return _Section(
        f"# {_md_text(inputs.title)}\n\n{_md_text(inputs.intro.strip())} "
        f"Generated by auvdmpc {_md_text(__version__)}.\n"
    )


def _anchor(title: str) -> str:
    """The id of a section heading (lower case, words joined by '-'), as GitHub makes it."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def _h2_title(section: _Section) -> str | None:
    match = re.match(r"## (.+)", section.markdown)
    return match.group(1).strip() if match else None


def _toc_section(sections: Sequence[_Section]) -> _Section:
    """Links to every ``##`` section that follows (both files; ids added to the HTML)."""
    titles = [title for title in map(_h2_title, sections) if title is not None]
    items = "\n".join(f"{n}. [{title}](#{_anchor(title)})" for n, title in enumerate(titles, 1))
    links = "\n".join(f'<li><a href="#{_anchor(t)}">{html.escape(t)}</a></li>' for t in titles)
    page = f'<nav class="toc"><strong>Contents</strong>\n<ol>\n{links}\n</ol></nav>\n'
    return _Section(f"**Contents**\n\n{items}\n", page)


def _html_of(section: _Section, renderer: MarkdownIt) -> str:
    """A section's HTML: its heading gets its id, every table a box as wide as the page."""
    page = section.html if section.html is not None else renderer.render(section.markdown)
    title = _h2_title(section)
    if title is not None:
        page = page.replace("<h2>", f'<h2 id="{_anchor(title)}">', 1)
    return page.replace("<table>", '<div class="table-wrap"><table>').replace(
        "</table>", "</table></div>"
    )


def _detail_sections(inputs: ReportInputs) -> list[_Section]:
    """The sections after the summary that have content (no claims: no claims section)."""
    details = []
    if inputs.claims:
        details.append(_claims_section(inputs.claims))
    if inputs.timing_table:
        details.append(_timing_section(inputs.timing_table, inputs.timing_note))
    if inputs.ca_check is not None:
        details.append(_ca_section(inputs.ca_check))
    details += [_runs_section(inputs), _metrics_section(inputs)]
    if inputs.observer_table:
        details.append(_observer_section(inputs.observer_table))
    details.append(_scenario_section(inputs.scenario_yaml))
    if inputs.notes:
        details.append(_notes_section(inputs.notes))
    return details


def write_report(out_dir: Path, inputs: ReportInputs) -> tuple[Path, Path]:
    """Write ``report.md`` and a self-contained ``report.html`` into ``out_dir``.

    Both carry the same sections, in order: header, contents, the summary
    (:func:`summary_section`), then the details: comparison with the paper's claims, Table 2
    analogue with the paper's MATLAB times and how it was timed, collision-avoidance check
    with its verdict, runs, metrics of every run (rows metrics, columns runs), observer
    comparison, scenario (YAML, collapsible), notes, the interactive 3-D view (HTML; the
    Markdown points to it) and every figure. Both files are written atomically.

    Parameters
    ----------
    out_dir
        Report directory; figure, result and metrics paths of ``inputs`` are relative to it.
    inputs
        What to report.

    Returns
    -------
    tuple of Path
        ``(report.md, report.html)``.
    """
    if not isinstance(inputs, ReportInputs):
        raise ValueError(f"inputs: expected ReportInputs, got {type(inputs).__name__}")
    out = Path(out_dir)
    # The figures are read first: a missing one fails before the slow plotly rendering.
    figures = _figure_sections(out, inputs.figures)
    details = [summary_section(inputs), *_detail_sections(inputs)]
    details += [_interactive_section(inputs.runs), *figures]
    sections = [_header_section(inputs), _toc_section(details), *details]
    markdown = "\n".join(section.markdown for section in sections)
    renderer = MarkdownIt("commonmark", {"html": False}).enable("table")
    body = "\n".join(_html_of(section, renderer) for section in sections)
    page = (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f'<meta http-equiv="Content-Security-Policy" content="{_CSP}">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{html.escape(inputs.title)}</title>\n<style>{_CSS}</style>\n</head>\n"
        f"<body>\n{_ERROR_COLLECTOR}\n{body}\n</body>\n</html>\n"
    )
    md_path = atomic_write_text(out / "report.md", markdown)
    html_path = atomic_write_text(out / "report.html", page)
    return md_path, html_path
