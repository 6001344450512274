"""``auvdmpc bench``: the speed benchmark of BENCHMARKS.md, in one process, one table, one JSON.

Sections (each a key of the result):

``schemes``
    Schemes (a), (b), (c) on the paper scenario (600 s): wall time of the whole closed
    loop, real-time factor, the closed loop's own buckets (controllers, plant, observers,
    logging), QP solves with their median and 99th-percentile solver time, peak RSS.
``reference``
    The same controllers, on the states recorded in a paper run, once with the fast path
    (DAQP on the exact blocks of :mod:`auvdmpc.mpc.blocks`) and once with the cvxpy
    reference formulation of the same QPs (:class:`auvdmpc.mpc.qp.CvxpyReference`): time
    per period of the fleet, the ratio, and how far the two commands are apart.
``floor``
    On the fast replay: the controllers' time against the time spent inside the QP solver
    (the calls of :class:`auvdmpc.mpc.blocks.BlockSolver` or of DAQP; everything else is
    overhead), against the solver time the controllers report, and against the time DAQP
    alone takes for the same QPs unsplit (the calls of the ``whole`` replay).
``scaling``
    N = 4 ... 256 vehicles in a grid formation with collision avoidance on: controller time
    per vehicle per period and its growth with N, real-time factor, peak RSS.
``cold_start``
    The first run in a fresh process, with the numba cache on disk and (full run only)
    with an empty cache, so that every kernel is compiled.

Timings are wall clock (``time.perf_counter``) on a machine that others may share: the
system load is recorded with every section, every figure is a median over repeats, and
ratios are the figures to compare. Nothing here asserts a time.

This module is the harness (options, sections, targets); the measuring tools are in
:mod:`auvdmpc.experiments.bench_instruments`, the cold-start child is
:mod:`auvdmpc.experiments.bench_child` and the table :mod:`auvdmpc.experiments.bench_format`.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from auvdmpc.config import COLLISION_FORMS, Scenario, builtin_scenario, with_overrides
from auvdmpc.experiments.bench_format import SCHEMES, format_table
from auvdmpc.experiments.bench_instruments import (
    closed_loop_run,
    load_average,
    machine_info,
    record_controller_inputs,
    replay,
)
from auvdmpc.formation import formation_offsets
from auvdmpc.mpc import make_solver
from auvdmpc.mpc.qp import SolverUnavailable
from auvdmpc.paper import PAPER_RUN_DURATION_S, PAPER_RUN_TIME_S

Progress = Callable[[str, int, int], None]

#: Version of the JSON layout written by :func:`write_bench`.
BENCH_SCHEMA = "auvdmpc-bench/1"
#: What the cvxpy figures say when cvxpy is not installed (the ``reference`` extra).
REFERENCE_SKIPPED = "skipped: pip install 'auvdmpc[reference]'"

__all__ = [
    "BENCH_SCHEMA",
    "REFERENCE_SKIPPED",
    "SCHEMES",
    "BenchOptions",
    "closed_loop_run",
    "format_table",
    "grid_scenario",
    "paper_scenario",
    "record_controller_inputs",
    "replay",
    "run_bench",
    "write_bench",
]


@dataclass(frozen=True)
class BenchOptions:
    """Size of a benchmark run (:meth:`quick` is a smoke test of every section)."""

    duration: float = 600.0
    """Simulated time of the scheme runs [s] (Section 4: 600 s)."""
    repeats: int = 3
    """Repeats of every timed run; the table reports medians."""
    reference_periods: int = 100
    """Controller periods replayed with the cvxpy reference (the whole fleet each)."""
    scaling_sizes: tuple[int, ...] = (4, 16, 64, 256)
    """Fleet sizes of the scaling runs (grid formation, collision avoidance on)."""
    scaling_duration: float = 60.0
    """Simulated time of each scaling run [s]."""
    cold_start: bool = True
    """Whether to time the first run in fresh processes."""
    empty_cache: bool = True
    """Whether the cold start is also timed with an empty numba cache (everything compiled,
    about a minute)."""
    quick: bool = False
    """Marks a smoke-test run in the result (the figures are then not representative)."""
    collision_form: str | None = None
    """``outer.collision.form`` of every timed run; None keeps the paper scenario's own
    (robust). ``"midpoint"`` times the closed loop as it was before the robust default."""

    def __post_init__(self) -> None:
        for name in ("duration", "scaling_duration"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a time > 0 s, got {value!r}")
        for name in ("repeats", "reference_periods"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: expected an integer >= 1, got {value!r}")
        sizes = self.scaling_sizes
        if (
            not isinstance(sizes, tuple)
            or not sizes
            or any(isinstance(n, bool) or not isinstance(n, int) or n < 2 for n in sizes)
        ):
            raise ValueError(f"scaling_sizes: expected a tuple of integers >= 2, got {sizes!r}")
        if self.collision_form is not None and self.collision_form not in COLLISION_FORMS:
            raise ValueError(
                f"collision_form: expected None or one of {COLLISION_FORMS}, "
                f"got {self.collision_form!r}"
            )

    @classmethod
    def quick_run(cls) -> BenchOptions:
        """Short runs of every section: checks that the suite works, in well under a minute."""
        return cls(
            duration=20.0,
            repeats=1,
            reference_periods=5,
            scaling_sizes=(4, 9),
            scaling_duration=5.0,
            cold_start=True,
            empty_cache=False,
            quick=True,
        )


# -- scenarios -----------------------------------------------------------------------------
def _form_override(form: str | None) -> dict[str, Any]:
    return {} if form is None else {"outer.collision.form": form}


def paper_scenario(scheme: str, duration: float, form: str | None = None) -> Scenario:
    """The built-in paper scenario with ``scheme``, ``duration`` and collision ``form``."""
    return with_overrides(
        builtin_scenario("paper"),
        {"scheme": scheme, "duration": duration} | _form_override(form),
    )


def grid_scenario(n_auv: int, duration: float, seed: int = 0, form: str | None = None) -> Scenario:
    """Scheme (a) on the paper scenario with ``n_auv`` vehicles in a grid (7.5 m spacing).

    The default ring graph of N, collision avoidance on, and initial poses at the slots
    (the helix of eq. (66) at t = 0 plus the offsets) moved by up to 1 m in x, y, z and
    0.2 rad in psi, drawn from ``seed``: the paper's sampling box cannot hold 256
    vehicles 4 m apart.
    """
    base = builtin_scenario("paper")
    spacing = base.formation.spacing
    offsets = formation_offsets("grid", n_auv, spacing, None)
    start = base.reference.reference().evaluate(np.zeros(1))[0][0]
    rng = np.random.default_rng(seed)
    jitter = np.zeros((n_auv, 5))
    jitter[:, :3] = rng.uniform(-1.0, 1.0, (n_auv, 3))
    jitter[:, 4] = rng.uniform(-0.2, 0.2, n_auv)
    eta = start[None, :] + offsets + jitter
    return with_overrides(
        base,
        {
            "name": f"bench-grid-{n_auv}",
            "scheme": "a",
            "duration": duration,
            "formation.kind": "grid",
            "formation.n_auv": n_auv,
            "initial.kind": "explicit",
            "initial.eta": eta.tolist(),
            "outer.collision.enabled": True,
        }
        | _form_override(form),
    )


# -- section 1: closed-loop runs -----------------------------------------------------------


def _medians(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Median of every numeric field over repeats (booleans: all of them)."""
    out: dict[str, Any] = {}
    for key in rows[0]:
        values = [row[key] for row in rows]
        if isinstance(values[0], bool):
            out[key] = all(values)
        elif isinstance(values[0], int | float):
            out[key] = float(np.median(values))
        else:
            out[key] = values[0]
    return out


def scheme_section(options: BenchOptions, progress: Progress | None = None) -> dict[str, Any]:
    """Schemes (a), (b), (c) on the paper scenario, ``repeats`` times each, interleaved."""
    for scheme in SCHEMES:  # load the numba cache and warm the code paths of each scheme
        closed_loop_run(paper_scenario(scheme, min(options.duration, 5.0), options.collision_form))
    runs: dict[str, list[dict[str, Any]]] = {scheme: [] for scheme in SCHEMES}
    total = options.repeats * len(SCHEMES)
    done = 0
    for _ in range(options.repeats):
        for scheme in SCHEMES:  # interleaved, so that a change of load hits every scheme
            load = load_average()
            row = closed_loop_run(paper_scenario(scheme, options.duration, options.collision_form))
            runs[scheme].append(row | {"load": load})
            done += 1
            if progress is not None:
                progress("schemes", done, total)
    out: dict[str, Any] = {}
    for scheme in SCHEMES:
        median = _medians([{k: v for k, v in r.items() if k != "load"} for r in runs[scheme]])
        out[scheme] = {
            "median": median,
            "repeats": runs[scheme],
            "paper_matlab_s": PAPER_RUN_TIME_S[scheme],
            "paper_matlab_s_scaled_to_duration": PAPER_RUN_TIME_S[scheme]
            * options.duration
            / PAPER_RUN_DURATION_S,
        }
    a = out["a"]["median"]["controller_s"]
    out["ratios"] = {
        "controller_b_over_a": out["b"]["median"]["controller_s"] / a,
        "controller_c_over_a": out["c"]["median"]["controller_s"] / a,
        "wall_b_over_a": out["b"]["median"]["wall_s"] / out["a"]["median"]["wall_s"],
        "paper_b_over_a": PAPER_RUN_TIME_S["b"] / PAPER_RUN_TIME_S["a"],
        "paper_c_over_a": PAPER_RUN_TIME_S["c"] / PAPER_RUN_TIME_S["a"],
    }
    return out


def reference_available() -> bool:
    """Whether the cvxpy reference can run here (the ``reference`` extra is installed)."""
    try:
        make_solver("cvxpy")
    except SolverUnavailable:
        return False
    return True


def _median_of_medians(runs: Sequence[Mapping[str, Any]], key: str) -> float:
    return float(np.median([np.median(r[key]) for r in runs]))


def _max_differences(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, float]:
    """Largest absolute difference of the applied moves, per loop."""
    return {name: float(np.max(np.abs(a[name] - b[name]))) for name in b}


def _reference_entry(
    fast_runs: Sequence[Mapping[str, Any]],
    whole_runs: Sequence[Mapping[str, Any]],
    ref: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """Section ``reference`` of one scheme; ``ref`` None: the cvxpy figures are skipped."""
    first = fast_runs[0]
    fast_period = _median_of_medians(fast_runs, "period_s")
    fast_cpu = _median_of_medians(fast_runs, "period_cpu_s")
    whole_period = _median_of_medians(whole_runs, "period_s")
    entry: dict[str, Any] = {
        "periods": first["periods"],
        "vehicles": first["vehicles"],
        "fast_period_s": fast_period,
    }
    if ref is None:
        entry |= {"fast_period_cpu_s": fast_cpu, "skipped": REFERENCE_SKIPPED}
    else:
        ref_period = float(np.median(ref["period_s"]))
        ref_cpu = float(np.median(ref["period_cpu_s"]))
        entry |= {
            "reference_period_s": ref_period,
            "ratio": ref_period / fast_period,
            "fast_period_cpu_s": fast_cpu,
            "reference_period_cpu_s": ref_cpu,
            "ratio_cpu": ref_cpu / fast_cpu,
        }
    entry["fast_solve_s"] = {
        name: float(np.median([np.median(r["per_solve_s"][name]) for r in fast_runs]))
        for name in first["per_solve_s"]
    }
    if ref is not None:
        entry["reference_solve_s"] = {
            name: float(np.median(v)) for name, v in ref["per_solve_s"].items()
        }
        entry["max_command_difference"] = _max_differences(first["commands"], ref["commands"])
    return entry | {
        "whole_qp_period_s": whole_period,
        "whole_qp_over_fast": whole_period / fast_period,
        "max_command_difference_to_whole_qp": _max_differences(
            first["commands"], whole_runs[0]["commands"]
        ),
        "load": load_average(),
    }


def _floor_entry(
    fast_runs: Sequence[Mapping[str, Any]], whole_runs: Sequence[Mapping[str, Any]]
) -> dict[str, Any]:
    """Section ``floor`` of one scheme: controller time per solve against the solver's."""
    first = fast_runs[0]
    solves = sum(len(v) for v in first["per_solve_s"].values())
    controller = float(np.median([r["controller_s"] for r in fast_runs])) / solves
    solver = float(np.median([r["solver_s"] for r in fast_runs])) / solves
    reported = float(np.median([r["reported_solver_s"] for r in fast_runs])) / solves
    whole_solver = float(np.median([r["solver_s"] for r in whole_runs])) / solves
    return {
        "solves": solves,
        "controller_per_solve_s": controller,
        "solver_per_solve_s": solver,
        "controller_over_solver": controller / solver if solver > 0 else math.nan,
        "reported_solver_per_solve_s": reported,
        "controller_over_reported": controller / reported if reported > 0 else math.nan,
        "whole_qp_daqp_per_solve_s": whole_solver,
        "controller_over_whole_qp_daqp": controller / whole_solver,
        "block_solver_calls": first["block_solves"],
        "blocks_by_unconstrained_check": first["blocks_unconstrained"],
        "blocks_by_daqp": first["blocks_daqp"],
    }


def reference_section(
    options: BenchOptions, progress: Progress | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Sections 2 (fast path against cvxpy, same states) and 3 (the solver floor).

    Every scheme's controllers are replayed on the states of one recorded paper run three
    ways: the fast path, DAQP on the whole (unsplit) QP as before the block split, and the
    cvxpy reference. The moves of the fast path and of the whole QP must agree to the
    solver tolerance; cvxpy's interior point can be less accurate on the ill-conditioned
    inner QP (R = 1e-4; it then reports ``optimal_inaccurate`` with a higher objective).
    Without cvxpy the reference replay is skipped (:data:`REFERENCE_SKIPPED`); the fast
    path, the whole QP and the floor are measured all the same.
    """
    with_reference = reference_available()
    reference: dict[str, Any] = {}
    floor: dict[str, Any] = {}
    for step, scheme in enumerate(SCHEMES):
        scenario = paper_scenario(scheme, options.duration, options.collision_form)
        calls = record_controller_inputs(scenario, options.reference_periods)
        fast_runs: list[dict[str, Any]] = []
        whole_runs: list[dict[str, Any]] = []
        for _ in range(options.repeats):  # interleaved, as the schemes are
            fast_runs.append(replay(scenario, scheme, calls, "fast"))
            whole_runs.append(replay(scenario, scheme, calls, "whole"))
        ref = replay(scenario, scheme, calls, "reference") if with_reference else None
        reference[scheme] = _reference_entry(fast_runs, whole_runs, ref)
        floor[scheme] = _floor_entry(fast_runs, whole_runs)
        if progress is not None:
            progress("reference", step + 1, len(SCHEMES))
    return reference, floor


# -- section 4: scaling --------------------------------------------------------------------
def scaling_section(options: BenchOptions, progress: Progress | None = None) -> dict[str, Any]:
    """Grid fleets of every size in ``options.scaling_sizes``, ``repeats`` runs each."""
    form = options.collision_form
    closed_loop_run(grid_scenario(options.scaling_sizes[0], 2.0, form=form))  # warm the paths
    rows: list[dict[str, Any]] = []
    for step, n in enumerate(options.scaling_sizes):
        load = load_average()
        runs = [
            closed_loop_run(grid_scenario(n, options.scaling_duration, form=form))
            for _ in range(options.repeats)
        ]
        rows.append({"n_auv": n, "load": load} | _medians(runs))
        if progress is not None:
            progress("scaling", step + 1, len(options.scaling_sizes))
    base = rows[0]["controller_per_vehicle_period_s"]
    for row in rows:
        row["growth"] = row["controller_per_vehicle_period_s"] / base
    return {"spacing_m": builtin_scenario("paper").formation.spacing, "rows": rows}


# -- section 6: cold start -----------------------------------------------------------------
def cold_start_run(
    duration: float, cache_dir: str | None = None, form: str | None = None
) -> dict[str, Any]:
    """The paper run (scheme a) as the first thing a fresh Python process does.

    ``process_s`` is measured from spawning the interpreter to its exit; the child
    (:mod:`auvdmpc.experiments.bench_child`) reports its imports, the build, the run
    (numba's cache loading or compilation included) and its peak RSS. With ``cache_dir``
    numba uses that (empty) cache, so everything compiles; ``form`` is the collision form
    (None: the scenario's own).
    """
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "auvdmpc.experiments.bench_child", repr(float(duration))]
        + ([] if form is None else [form]),
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["no output"]
        raise RuntimeError(f"cold-start child failed ({proc.returncode}): {tail[0]}")
    return json.loads(proc.stdout.strip().splitlines()[-1]) | {"process_s": elapsed}


def cold_start_section(options: BenchOptions, progress: Progress | None = None) -> dict[str, Any]:
    """Fresh processes: with the numba cache on disk (repeated), and with an empty cache."""
    out: dict[str, Any] = {"duration_s": options.duration}
    form = options.collision_form
    cold_start_run(min(options.duration, 5.0), form=form)  # the on-disk cache complete
    warm = [cold_start_run(options.duration, form=form) for _ in range(options.repeats)]
    out["cached"] = _medians(warm) | {"load": load_average()}
    if progress is not None:
        progress("cold start", 1, 2 if options.empty_cache else 1)
    if options.empty_cache:
        with tempfile.TemporaryDirectory(prefix="auvdmpc-numba-") as cache:
            empty = cold_start_run(options.duration, cache, form)
            out["empty_cache"] = empty | {"load": load_average()}
        if progress is not None:
            progress("cold start", 2, 2)
    return out


# -- all sections --------------------------------------------------------------------------
def targets(result: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The targets of BENCHMARKS.md against what was measured, one dict per target.

    A target whose section was skipped has ``met`` None and the reason in ``skipped``.
    """
    schemes = result["schemes"]
    a = schemes["a"]["median"]
    b_over_a = schemes["ratios"]["controller_b_over_a"]
    share = 100 * a["plant_observer_fraction"]
    rows: list[tuple[str, str, float, bool]] = [
        ("real-time factor, scheme (a), paper", ">= 1000", a["real_time_factor"],
         a["real_time_factor"] >= 1000),
        ("plant + observers, % of the closed loop, (a)", "< 10", share, share < 10),
        ("peak RSS, paper scenario, (a) [MB]", "< 250", a["peak_rss_mb"], a["peak_rss_mb"] < 250),
        ("controller time (b) / (a) (paper: 4.9)", ">= 3", b_over_a, b_over_a >= 3),
    ]  # fmt: skip
    skipped: dict[str, str] = {}
    ref = result.get("reference", {}).get("a")
    if ref is not None:
        name = "cvxpy / fast path, per period, (a)"
        if "skipped" in ref:
            rows.append((name, ">= 30", math.nan, False))
            skipped[name] = ref["skipped"]
        else:
            rows.append((name, ">= 30", ref["ratio"], ref["ratio"] >= 30))
    floor = result.get("floor", {}).get("a")
    if floor is not None:
        value = floor["controller_over_solver"]
        rows.append(("controller / time in the QP solver, (a)", "<= 3", value, value <= 3))
    scaling = result.get("scaling")
    if scaling is not None:
        first, last = scaling["rows"][0], scaling["rows"][-1]
        rows.append(
            (
                f"controller per vehicle, N = {last['n_auv']} / N = {first['n_auv']}",
                "<= 1.5",
                last["growth"],
                last["growth"] <= 1.5,
            )
        )
        peak = last["peak_rss_mb"]
        rows.append((f"peak RSS, N = {last['n_auv']} [MB]", "< 2048", peak, peak < 2048))
    cold = result.get("cold_start", {}).get("cached")
    if cold is not None:
        seconds = cold["process_s"]
        rows.append(("cold start, cached kernels [s]", "< 5", seconds, seconds < 5))
    out: list[dict[str, Any]] = []
    for name, target, value, met in rows:
        row = {"name": name, "target": target, "measured": float(value), "met": bool(met)}
        out.append(row | {"met": None, "skipped": skipped[name]} if name in skipped else row)
    return out


def run_bench(
    options: BenchOptions | None = None, progress: Progress | None = None
) -> dict[str, Any]:
    """Run every section and return the result (JSON-ready once :func:`write_bench` cleans it).

    Parameters
    ----------
    options
        Sizes (default: the full benchmark; :meth:`BenchOptions.quick_run` for a smoke test).
    progress
        Called as ``progress(section, done, total)``.
    """
    opts = BenchOptions() if options is None else options
    started = time.perf_counter()
    result: dict[str, Any] = {
        "schema": BENCH_SCHEMA,
        "options": asdict(opts),
        "machine": machine_info(),
        "load_start": load_average(),
    }
    # Cold starts first: they spawn processes, and the rest of the suite then runs in a
    # process whose caches are all loaded.
    if opts.cold_start:
        result["cold_start"] = cold_start_section(opts, progress)
    result["schemes"] = scheme_section(opts, progress)
    result["scaling"] = scaling_section(opts, progress)
    result["reference"], result["floor"] = reference_section(opts, progress)
    result["targets"] = targets(result)
    result["load_end"] = load_average()
    result["bench_wall_s"] = time.perf_counter() - started
    return result


def write_bench(result: Mapping[str, Any], path: str | Path) -> Path:
    """Write the result as JSON (atomically; NaN becomes null), creating the directory."""
    # imported here: results brings in xarray, which the timed runs do not need (peak RSS)
    from auvdmpc.results import write_json

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    return write_json(out, result)
