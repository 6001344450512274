"""``auvdmpc bench --quick`` runs every section and writes well-formed JSON (no timing asserts)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from auvdmpc.cli import main
from auvdmpc.config import COLLISION_FORMS, builtin_scenario
from auvdmpc.experiments.bench import (
    BENCH_SCHEMA,
    SCHEMES,
    BenchOptions,
    grid_scenario,
    paper_scenario,
)


def _positive(value: object) -> bool:
    return isinstance(value, int | float) and math.isfinite(value) and value > 0


def test_quick_bench_writes_every_section(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--quiet", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "targets" in printed and str(out) in printed
    result = json.loads(out.read_text())
    assert result["schema"] == BENCH_SCHEMA
    assert result["options"]["quick"] is True
    assert result["machine"]["logical_cores"] >= 1
    for scheme in SCHEMES:
        median = result["schemes"][scheme]["median"]
        assert median["complete"] is True
        assert median["simulated_s"] == pytest.approx(result["options"]["duration"])
        for key in (
            "wall_s",
            "real_time_factor",
            "controller_s",
            "plant_observer_s",
            "peak_rss_mb",
        ):
            assert _positive(median[key]), key
        # every period solves two QPs per vehicle (dual loop) or one (single loop)
        loops = 1 if scheme == "c" else 2
        assert median["solves"] == 4 * loops * result["options"]["duration"] / 0.5
        assert median["solve_p99_s"] >= median["solve_median_s"] > 0
        ref = result["reference"][scheme]
        assert ref["periods"] == result["options"]["reference_periods"]
        assert _positive(ref["ratio"])
        # the fast path (exact blocks + unconstrained check) is the whole QP's solution
        assert max(ref["max_command_difference_to_whole_qp"].values()) < 1e-6
        floor = result["floor"][scheme]
        assert floor["solver_per_solve_s"] <= floor["controller_per_solve_s"]
    sizes = [row["n_auv"] for row in result["scaling"]["rows"]]
    assert sizes == list(result["options"]["scaling_sizes"])
    assert result["scaling"]["rows"][0]["growth"] == pytest.approx(1.0)
    cold = result["cold_start"]["cached"]
    assert cold["complete"] is True and cold["process_s"] >= cold["in_process_s"] > 0
    assert {t["name"] for t in result["targets"]} and all(
        isinstance(t["met"], bool) and math.isfinite(t["measured"]) for t in result["targets"]
    )


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"duration": 0.0}, "duration"),
        ({"repeats": 0}, "repeats"),
        ({"reference_periods": 1.5}, "reference_periods"),
        ({"scaling_sizes": (4, 1)}, "scaling_sizes"),
        ({"scaling_duration": float("nan")}, "scaling_duration"),
        ({"collision_form": "tube"}, "collision_form"),
    ],
)
def test_options_are_validated(changes: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        BenchOptions(**changes)  # type: ignore[arg-type]


def test_foreground_progress_has_no_drawing_thread_and_skips_updates_between_redraws(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The bar of in-process commands (run, bench): no rich drawing thread wakes up during
    the timed run, updates within REDRAW_S of the last redraw are dropped, and the first
    and the final update of a stage always get through."""
    import threading

    import auvdmpc.cli as cli

    clock = [100.0]
    monkeypatch.setattr(cli.time, "monotonic", lambda: clock[0])
    threads = threading.active_count()
    with cli._Progress(quiet=False, redraw_in_background=False) as bar:
        assert threading.active_count() == threads
        drawn: list[int] = []
        real_update = bar._bar.update
        monkeypatch.setattr(
            bar._bar,
            "update",
            lambda task, **kw: (drawn.append(kw["completed"]), real_update(task, **kw)),
        )
        for done in range(1, 101):  # 100 periods, 0.01 s apart
            bar.update("scheme (a)", done, 100)
            clock[0] += 0.01
        assert threading.active_count() == threads
    assert drawn[0] == 1 and drawn[-1] == 100
    assert 8 <= len(drawn) <= 12  # about one redraw per 0.1 s of the 1 s run
    with cli._Progress(quiet=False) as bar:  # background redraws: rich's own thread
        assert threading.active_count() == threads + 1


def test_without_cvxpy_every_other_section_runs_and_the_cvxpy_rows_say_how_to_get_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A plain ``pip install .`` has no cvxpy (the ``reference`` extra): bench still exits 0."""
    import importlib.util

    from auvdmpc.experiments.bench import REFERENCE_SKIPPED, reference_available
    from auvdmpc.mpc.qp import SolverUnavailable, make_solver

    real_find_spec = importlib.util.find_spec

    def find_spec(name: str, *args: object, **kwargs: object) -> object:
        if name == "cvxpy" or name.startswith("cvxpy."):
            return None
        return real_find_spec(name, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(importlib.util, "find_spec", find_spec)
    with pytest.raises(SolverUnavailable):  # the package is missing as far as auvdmpc can tell
        make_solver("cvxpy")
    assert not reference_available()
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--quiet", "--no-cold-start", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert REFERENCE_SKIPPED == "skipped: pip install 'auvdmpc[reference]'"
    lines = printed.splitlines()
    start = lines.index(
        "same controllers, same recorded states: fast path, DAQP on the whole QP, cvxpy"
    )
    rows = lines[start + 3 : start + 3 + len(SCHEMES)]
    assert [row.split()[0] for row in rows] == list(SCHEMES)
    assert all(row.endswith(REFERENCE_SKIPPED) for row in rows), rows
    result = json.loads(out.read_text())
    for scheme in SCHEMES:
        ref = result["reference"][scheme]
        assert ref["skipped"] == REFERENCE_SKIPPED and "ratio" not in ref
        # the fast path and the whole QP are still measured, and still agree
        assert _positive(ref["fast_period_s"]) and _positive(ref["whole_qp_period_s"])
        assert max(ref["max_command_difference_to_whole_qp"].values()) < 1e-6
        assert result["floor"][scheme]["solver_per_solve_s"] > 0
        assert result["schemes"][scheme]["median"]["complete"] is True
    assert [row["n_auv"] for row in result["scaling"]["rows"]] == [4, 9]
    (cvxpy,) = [t for t in result["targets"] if t["name"].startswith("cvxpy")]
    assert cvxpy["met"] is None and cvxpy["skipped"] == REFERENCE_SKIPPED
    assert any(line.strip().startswith("cvxpy") and REFERENCE_SKIPPED in line for line in lines)


@pytest.mark.parametrize("form", COLLISION_FORMS)
def test_collision_form_reaches_every_timed_scenario(form: str) -> None:
    """``bench --collision-form`` times that form (the midpoint form: the loop before the
    robust default, BENCHMARKS.md 'Side by side'); None keeps the scenario's own."""
    assert paper_scenario("b", 10.0, form).outer.collision.form == form
    assert grid_scenario(9, 5.0, form=form).outer.collision.form == form
    default = builtin_scenario("paper").outer.collision.form
    assert paper_scenario("a", 10.0).outer.collision.form == default
