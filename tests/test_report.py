"""report.md and report.html (auvdmpc.report) from synthetic runs, checked in a browser.

The browser test runs Debian's chromium headless on report.html and reads the DOM it
dumps: the page's own script sets ``data-rendered="1"`` once plotly has drawn and records
script errors and blocked requests (Content-Security-Policy) in ``data-errors``.
Without chromium the test fails when ``CI`` is set (CI installs it) and is skipped
otherwise.
"""

from __future__ import annotations

import base64
import html
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import pytest
import xarray as xr

from auvdmpc import plots
from auvdmpc.experiments.reproduce import _timing_rows
from auvdmpc.metrics.run import compute_metrics
from auvdmpc.report import (
    PAPER_RUN_TIME_S,
    ReportInputs,
    RunArtifacts,
    _flatten,
    write_report,
)
from synthetic import synthetic_result, synthetic_runs

CA_HELD: dict[str, Any] = {
    "n_seeds": 5,
    "duration": 80.0,
    "r_s": 3.0,
    "schemes": {
        scheme: {
            "seeds_below_r_s_without": 3,
            "seeds_below_r_s_with": 0,
            "worst_min_distance_without_m": 0.62,
            "worst_min_distance_with_m": 3.1,
        }
        for scheme in ("a", "b")
    },
}

CLAIMS = [
    ("FTESO (7) settles faster than ESO (67)", "1.2 s against 3.9 s", "confirmed"),
    ("Laguerre cuts the run time by 79.7 %", "73.4 % (wall time)", "partly: smaller cut"),
]


def make_inputs(out_dir: Path, runs: dict[str, xr.Dataset], **changes: Any) -> ReportInputs:
    """Report inputs over ``runs``; unless ``figures`` is given, two are drawn in ``out_dir``."""
    figures = [
        ("Figure 17 analogue: trajectories", "figures/fig17.png"),
        ("Figure 6 analogue: pair distances", "figures/fig06.png"),
    ]
    if "figures" not in changes:
        plots.trajectories_per_scheme(runs, out_dir / figures[0][1])
        without = synthetic_result("a", collision_avoidance=False, duration=20.0)
        plots.pair_distances(without, next(iter(runs.values())), out_dir / figures[1][1])
    artifacts = {}
    for n, (label, ds) in enumerate(runs.items()):
        artifacts[f"run{n}"] = RunArtifacts(
            label=label,
            dataset=ds,
            metrics=compute_metrics(ds),
            result_path=f"runs/{n}/result.nc",
            metrics_path=f"runs/{n}/metrics.json",
        )
    fields: dict[str, Any] = {
        "title": "Synthetic reproduction report",
        "scenario_yaml": next(iter(runs.values())).attrs["scenario"],
        "runs": artifacts,
        "observer_table": [
            {"observer": name, "settling time [s]": stats["settling_time_s"]}
            for name, stats in artifacts["run0"].metrics["observers"].items()
        ],
        # the rows reproduce builds (they carry the paper's MATLAB times themselves)
        "timing_table": _timing_rows(
            {str(a.dataset.attrs["scheme"]): dict(a.metrics) for a in artifacts.values()}
        ),
        "ca_check": CA_HELD,
        "claims": CLAIMS,
        "figures": figures,
        "notes": [
            "The inner-loop weight R_i2 is 1e-4, not Table 1's 0.1 "
            "(docs/decisions.md 'Inner loop')."
        ],
    }
    fields.update(changes)
    return ReportInputs(**fields)


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[ReportInputs, Path, Path]:
    out = tmp_path_factory.mktemp("report")
    inputs = make_inputs(out, synthetic_runs(duration=20.0))
    md_path, html_path = write_report(out, inputs)
    return inputs, md_path, html_path


class _Elements(HTMLParser):
    """Every element of a page with its attributes and the classes of its ancestors."""

    VOID = frozenset(
        "area base br col embed hr img input link meta source track wbr".split()
    )  # fmt: skip

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.elements: list[tuple[str, dict[str, str], tuple[str, ...]]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        attributes = {k: v or "" for k, v in attrs}
        self.elements.append((tag, attributes, tuple(self.stack)))
        if tag not in self.VOID:
            self.stack.append(attributes.get("class", ""))

    def handle_endtag(self, tag: str) -> None:
        if tag not in self.VOID and self.stack:
            self.stack.pop()


def escape(text: str) -> str:
    """Text as markdown-it writes it into HTML (quotes are left alone)."""
    return html.escape(text, quote=False)


def parse(page: str) -> _Elements:
    parser = _Elements()
    parser.feed(page)
    return parser


def test_md_and_html_hold_every_metric_and_run_label(
    report: tuple[ReportInputs, Path, Path],
) -> None:
    inputs, md_path, html_path = report
    md, page = md_path.read_text(encoding="utf-8"), html_path.read_text(encoding="utf-8")
    for run in inputs.runs.values():
        assert run.label in md and escape(run.label) in page
        assert run.result_path in md and run.result_path in page
        names = _flatten(run.metrics)
        assert "observers.fteso.settling_time_s" in names  # nested metrics are flattened
        for name in names:
            assert f"`{name}`" in md, name
            assert f"<code>{escape(name)}</code>" in page, name
    for claim in CLAIMS:
        for part in claim:
            assert part in md and escape(part) in page
    assert inputs.notes[0] in md and escape(inputs.notes[0]) in page


def test_the_metrics_table_has_one_row_per_metric_and_one_column_per_run(
    report: tuple[ReportInputs, Path, Path],
) -> None:
    inputs, md_path, _ = report
    md = md_path.read_text(encoding="utf-8")
    section = md.split("## Metrics of every run")[1].split("\n## ")[0]
    rows = [line for line in section.splitlines() if line.startswith("| `")]
    first = next(iter(inputs.runs.values()))
    assert len(rows) == len(_flatten(first.metrics))
    row = next(r for r in rows if r.startswith("| `qp_solves`"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # 20 s at 0.5 s: 40 periods x 4 AUVs x (2 loops for a, b; 1 for c)
    assert cells[1:] == ["320", "320", "160"]


def test_timing_table_puts_the_papers_matlab_times_beside_ours(
    report: tuple[ReportInputs, Path, Path],
) -> None:
    _, md_path, html_path = report
    md = md_path.read_text(encoding="utf-8")
    page = html_path.read_text(encoding="utf-8")
    section = md.split("## Computation time (Table 2 analogue)")[1].split("\n## ")[0]
    header = next(line for line in section.splitlines() if line.startswith("| scheme"))
    assert sum("matlab" in cell.lower() for cell in header.split("|")) == 1  # once, not twice
    for scheme, seconds in PAPER_RUN_TIME_S.items():
        row = next(line for line in section.splitlines() if line.startswith(f"| {scheme} |"))
        assert row.rstrip(" |").endswith(f"{seconds:g}")
        assert f"<td>{seconds:g}</td>" in page
    assert PAPER_RUN_TIME_S == {"a": 11.75, "b": 57.91, "c": 43.62}  # Table 2 of the paper


def test_collision_verdict_follows_the_numbers(
    report: tuple[ReportInputs, Path, Path], tmp_path: Path
) -> None:
    failed = {
        **CA_HELD,
        "schemes": {
            **CA_HELD["schemes"],
            "b": {**CA_HELD["schemes"]["b"], "seeds_below_r_s_with": 1},
        },
    }
    runs = {"(a)": synthetic_result("a", duration=10.0)}
    md_failed, _ = write_report(tmp_path, make_inputs(tmp_path, runs, ca_check=failed, figures=[]))
    held = report[1].read_text(encoding="utf-8").split("## Collision")[1].split("\n## ")[0]
    fail = md_failed.read_text(encoding="utf-8").split("## Collision")[1].split("\n## ")[0]
    assert "collision avoidance held" in held and "failed" not in held
    assert "| a | 3 | 0 | 0.62 | 3.1 |" in held
    assert "collision avoidance failed** in scheme(s) b:" in fail and "held" not in fail
    assert "| b | 3 | 1 | 0.62 | 3.1 |" in fail


def test_html_is_self_contained(report: tuple[ReportInputs, Path, Path]) -> None:
    inputs, _, html_path = report
    page = html_path.read_text(encoding="utf-8")
    elements = parse(page).elements
    external = re.compile(r"^\s*(https?:)?//", re.IGNORECASE)
    for tag, attrs, _ in elements:
        for name in ("src", "href"):
            assert not external.match(attrs.get(name, "")), (tag, attrs.get(name))
        assert tag != "link", attrs
        if tag == "script":
            assert "src" not in attrs
    csp = [
        a
        for t, a, _ in elements
        if t == "meta" and a.get("http-equiv") == "Content-Security-Policy"
    ]
    assert len(csp) == 1 and "default-src 'none'" in csp[0]["content"]
    # Every figure is embedded byte for byte.
    images = [a["src"] for t, a, _ in elements if t == "img"]
    assert len(images) == len(inputs.figures)
    out_dir = html_path.parent
    for src, (_, relative) in zip(images, inputs.figures, strict=True):
        prefix = "data:image/png;base64,"
        assert src.startswith(prefix)
        assert base64.b64decode(src[len(prefix) :]) == (out_dir / relative).read_bytes()
    assert "<details>" in page and html.escape("controller_period: 0.5") in page


def test_markdown_links_figures_and_keeps_the_scenario_collapsible(
    report: tuple[ReportInputs, Path, Path],
) -> None:
    inputs, md_path, _ = report
    md = md_path.read_text(encoding="utf-8")
    for title, relative in inputs.figures:
        assert f"![{title}]({relative})" in md
    assert "<details><summary>" in md and "```yaml\n" + inputs.scenario_yaml.rstrip() in md


def test_invalid_inputs_are_rejected(tmp_path: Path) -> None:
    runs = {"(a)": synthetic_result("a", duration=10.0)}
    with pytest.raises(ValueError, match="figures\\[0\\]"):
        make_inputs(tmp_path, runs, figures=[("abs", str(tmp_path / "x.png"))])
    with pytest.raises(ValueError, match="ca_check\\['schemes'\\]\\['a'\\]"):
        make_inputs(tmp_path, runs, figures=[], ca_check={**CA_HELD, "schemes": {"a": {}}})
    with pytest.raises(ValueError, match="claims\\[0\\]"):
        make_inputs(tmp_path, runs, figures=[], claims=[("only a claim",)])
    with pytest.raises(ValueError, match="result_path"):
        RunArtifacts("x", runs["(a)"], {}, "/abs/result.nc", "metrics.json")
    # A missing figure is found before anything is written.
    missing = make_inputs(tmp_path / "m", runs, figures=[("gone", "figures/gone.png")])
    with pytest.raises(ValueError, match=r"gone\.png"):
        write_report(tmp_path / "m", missing)
    assert not (tmp_path / "m" / "report.md").exists()
    assert not (tmp_path / "m" / "report.html").exists()


def _chromium() -> str | None:
    if Path("/usr/bin/chromium").is_file():
        return "/usr/bin/chromium"
    return shutil.which("chromium")


def test_report_renders_in_headless_chromium(
    report: tuple[ReportInputs, Path, Path], tmp_path: Path
) -> None:
    browser = _chromium()
    if browser is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is required in CI (apt-get install -y chromium)")
        pytest.skip("chromium not installed (apt-get install -y chromium); CI runs this test")
    _, _, html_path = report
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
        html_path.as_uri(),
    ]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    elements = parse(done.stdout).elements
    body = next(attrs for tag, attrs, _ in elements if tag == "body")
    assert "data-errors" not in body, body.get("data-errors")
    assert body.get("data-rendered") == "1"
    drawn = [
        tag
        for tag, _, ancestors in elements
        if tag in ("svg", "canvas") and any("js-plotly-plot" in c for c in ancestors)
    ]
    assert drawn, "no svg or canvas inside the plotly div"


#: Appended to a copy of report.html by the layout test: measures the page at its width.
_LAYOUT_PROBE = """<script>
window.addEventListener("load", function () {
  var page = document.documentElement;
  var wide = [];
  document.querySelectorAll("table").forEach(function (table, n) {
    var box = table.parentElement;
    if (table.getBoundingClientRect().right > window.innerWidth + 0.5 ||
        table.scrollWidth > box.clientWidth + 0.5) {
      wide.push(n + ":" + table.scrollWidth + ">" + box.clientWidth);
    }
  });
  document.body.dataset.viewport = String(window.innerWidth);
  document.body.dataset.pageScrollWidth = String(page.scrollWidth);
  document.body.dataset.tables = String(document.querySelectorAll("table").length);
  document.body.dataset.wideTables = wide.join(" ");
});
</script>"""


def dump_dom_at(browser: str, page: Path, profile: Path, width: int = 1280) -> str:
    """The DOM of ``page`` after load, as headless chromium lays it out ``width`` px wide."""
    command = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--window-size={width},900",
        f"--user-data-dir={profile}",
        "--virtual-time-budget=10000",
        "--dump-dom",
        page.as_uri(),
    ]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def check_layout_at_1280(browser: str, html_path: Path, tmp_path: Path) -> None:
    """No table of ``html_path`` makes the page scroll sideways, or is cut, at 1280 px."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    probe = tmp_path / "probe.html"
    probe.write_text(
        html_path.read_text(encoding="utf-8").replace("</body>", _LAYOUT_PROBE + "\n</body>"),
        encoding="utf-8",
    )
    elements = parse(dump_dom_at(browser, probe, tmp_path / "profile")).elements
    body = next(attrs for tag, attrs, _ in elements if tag == "body")
    assert body["data-viewport"] == "1280"
    assert int(body["data-tables"]) >= 5
    assert int(body["data-page-scroll-width"]) <= 1280, body
    assert body["data-wide-tables"] == "", body["data-wide-tables"]


def test_report_opens_with_the_summary_and_a_table_of_contents(
    report: tuple[ReportInputs, Path, Path],
) -> None:
    inputs, md_path, html_path = report
    md = md_path.read_text(encoding="utf-8")
    headings = re.findall(r"^## (.+)$", md, flags=re.M)
    assert headings[0] == "Summary"
    summary = md.split("## Summary")[1].split("\n## ")[0]
    for claim, _, verdict in inputs.claims:  # every verdict, before the details
        assert f"| {claim} | **{verdict}** |" in summary
    assert "settling time [s]" in summary and "steady error (RMS) [m]" in summary
    assert "min. distance [m]" in summary and "Collision-free seeds" in summary
    assert "(a) 5/5 with collision avoidance, 2/5 without" in summary  # 3 of 5 seeds below
    assert "**Speed**" in summary
    first = next(iter(inputs.runs.values()))
    assert _format_cell(first.metrics["settling_time_s"]) in summary
    page = html_path.read_text(encoding="utf-8")
    elements = parse(page).elements
    ids = [a["id"] for tag, a, _ in elements if tag == "h2" and "id" in a]
    links = [a["href"] for tag, a, ancestors in elements if tag == "a" and "toc" in ancestors]
    assert len(ids) == len(headings) and links == [f"#{i}" for i in ids]
    assert ids[0] == "summary"
    assert page.index('id="summary"') < page.index('id="metrics-of-every-run"')


def _format_cell(value: float) -> str:
    from auvdmpc.report import _format

    return _format(value)


def test_no_table_is_wider_than_the_page_at_1280_px(
    report: tuple[ReportInputs, Path, Path], tmp_path: Path
) -> None:
    browser = _chromium()
    if browser is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is required in CI (apt-get install -y chromium)")
        pytest.skip("chromium not installed (apt-get install -y chromium); CI runs this test")
    check_layout_at_1280(browser, report[2], tmp_path)


def test_the_layout_probe_sees_a_table_wider_than_the_page(tmp_path: Path) -> None:
    """The check above can fail: a table of unbreakable cells, outside a box, is caught."""
    browser = _chromium()
    if browser is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is required in CI (apt-get install -y chromium)")
        pytest.skip("chromium not installed (apt-get install -y chromium); CI runs this test")
    cells = "".join(f"<td>{'x' * 40}</td>" for _ in range(6))
    wide = "".join(f"<table><tr>{cells}</tr></table>" for _ in range(5))
    page = tmp_path / "wide.html"
    page.write_text(f"<!DOCTYPE html><html><body>{wide}</body></html>", encoding="utf-8")
    with pytest.raises(AssertionError, match="page-scroll-width"):
        check_layout_at_1280(browser, page, tmp_path)
