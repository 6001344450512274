"""``auvdmpc reproduce``: every experiment of Section 4 of the paper, figures and report.

Runs (built-in ``paper`` scenario unless said otherwise):

==========  ======================================================================
``a``       scheme (a), collision avoidance on, the three observers side by side
``b``       scheme (b)
``c``       scheme (c)
``a_no_ca`` scheme (a) without collision avoidance (Figures 5-6, top)
``literal`` scheme (a) on ``paper-literal`` (Table 1 exactly as printed, R_i2 = 0.1)
==========  ======================================================================

plus the collision-avoidance check over 50 random initial conditions
(:mod:`auvdmpc.experiments.collision_check`). Every run's ``result.nc`` and
``metrics.json`` go to ``DIR/runs/<name>/``; figures to ``DIR/figures/``; ``report.md``
and ``report.html`` to ``DIR``. Each file is written atomically and as soon as it is
ready, so an interrupted reproduce keeps everything it finished.

The runs of the Table 2 analogue (``a``, ``b``, ``c``) are timed warm and alone: once every
run has finished, each is simulated twice more, one scheme at a time, after a short warm-up
in the same worker process, and the faster run is kept (:data:`TIMING_METHOD`); the first
run's extra wall time, numba's compilation or cache loading, is reported on a line of its
own and written to ``DIR/runs/<name>/timing.json``.
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Callable, Mapping
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import xarray as xr

from auvdmpc import plots
from auvdmpc.config import builtin_scenario, parse_scenario, scenario_to_yaml
from auvdmpc.experiments.collision_check import collision_check
from auvdmpc.experiments.runner import RunResult, simulate, write_run
from auvdmpc.paper import PAPER_RUN_TIME_S
from auvdmpc.report import (
    PAPER_COLUMN,
    SIMULATED_COLUMN,
    WALL_COLUMN,
    ReportInputs,
    RunArtifacts,
    write_report,
)
from auvdmpc.results import load_result, write_json
from auvdmpc.sim.stop import interrupt_flag

#: Simulated time of the warm-up before a Table 2 run is timed [s]: it compiles (or loads
#: from numba's cache) whatever the worker process has not run yet.
WARM_UP_S = 10.0

#: Timed runs of each Table 2 scheme after the warm-up; the faster one is kept.
WARM_REPEATS = 2

#: How the Table 2 runs are timed (printed under the table).
TIMING_METHOD = (
    "The Table 2 runs are timed warm and alone: once every run has finished, each scheme's "
    "run is simulated twice more, one scheme at a time (no other run of ours in parallel), "
    "in a worker process that has just simulated 10 s of the same scheme, so that nothing "
    "is compiled while it is timed. The faster of the two is the one written and analysed "
    "(every run gives the same result). The first run's extra wall time, numba's "
    "compilation or loading of its on-disk cache in a fresh worker, is shown on its own "
    "line."
)

#: The file beside ``result.nc`` of a Table 2 run with its cold and warm wall times.
TIMING_FILE = "timing.json"


@dataclass(frozen=True)
class RunSpec:
    """One run of the reproduction."""

    name: str
    label: str
    scenario: str
    scheme: str
    collision: bool
    timed: bool = False
    """Whether the run is one of Table 2 (timed warm, :data:`TIMING_METHOD`)."""


RUNS = (
    RunSpec("a", "(a) FTESO + dual-loop DMPC + Laguerre", "paper", "a", True, timed=True),
    RunSpec("b", "(b) FTESO + dual-loop DMPC", "paper", "b", True, timed=True),
    RunSpec("c", "(c) standard DMPC, no observer", "paper", "c", True, timed=True),
    RunSpec("a_no_ca", "(a) without collision avoidance", "paper", "a", False),
    RunSpec("literal", "(a) on paper-literal (R_i2 = 0.1)", "paper-literal", "a", True),
)


@dataclass(frozen=True)
class ReproduceOptions:
    """Size of the reproduction (``quick`` shrinks it to a smoke test)."""

    duration: float = 600.0
    """Simulated time of the main runs [s] (Section 4: 600 s)."""
    check_seeds: int = 50
    """Random initial conditions of the collision-avoidance check."""
    check_duration: float = 80.0
    """Simulated time of each check run [s]."""
    workers: int = 2
    """Worker processes (each run is single-threaded)."""

    @classmethod
    def quick(cls) -> ReproduceOptions:
        return cls(duration=40.0, check_seeds=2, check_duration=20.0, workers=2)


def _interrupted(run: RunResult) -> bool:
    """Whether a run stopped because of Ctrl-C (it is not a finished result)."""
    return run.stop_reason.interrupted


def _write_if_finished(future: Future[RunResult], directory: Path) -> None:
    """Write the run of ``future`` if it finished (complete, or stopped by the plant)."""
    if not future.done() or future.cancelled() or future.exception() is not None:
        return
    run = future.result()
    if not _interrupted(run):
        write_run(run, directory)


def _run_spec(spec: RunSpec, scenario_yaml: str, duration: float) -> RunResult:
    scenario = parse_scenario(scenario_yaml)
    return simulate(scenario, scheme=spec.scheme, duration=duration, collision=spec.collision)


def _warm_run(spec: RunSpec, scenario_yaml: str, duration: float) -> RunResult:
    """``spec`` after a :data:`WARM_UP_S` warm-up in this process: the faster of
    :data:`WARM_REPEATS` runs (a time slice lost to another process only adds time)."""
    _run_spec(spec, scenario_yaml, min(duration, WARM_UP_S))
    runs = [_run_spec(spec, scenario_yaml, duration) for _ in range(WARM_REPEATS)]
    return min(runs, key=lambda run: float(run.metrics["wall_time_s"]))


# -- the paper's claims, one function each (never tuned to agree) ---------------------------
Claim = tuple[str, str, str]
Metrics = Mapping[str, Any]


def _f(x: Any, unit: str = "", digits: int = 3) -> str:
    """A measured number for a claim: 3 significant digits, 'never' for a missing time."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "never"
    return f"{x:.{digits}g}{unit}"


def _verdict(ok: bool) -> str:
    return "holds" if ok else "does not hold"


def _observer_stat(a: Metrics, key: str) -> dict[str, Any]:
    """``key`` of every observer of run (a), the active one (FTESO (7)) first."""
    return {name: row[key] for name, row in a["observers"].items()}


def _claim_fteso_faster(a: Metrics) -> Claim:
    st = _observer_stat(a, "settling_time_s")
    first, *others = list(st)
    faster = math.isfinite(st[first]) and all(
        (not math.isfinite(st[k])) or st[first] < st[k] for k in others
    )
    return (
        "The FTESO (7) converges faster than the ESO (67) and the FTESO (68) (Fig. 4)",
        ", ".join(f"{k}: {_f(v, ' s')}" for k, v in st.items()) + " (5 %-of-peak settling)",
        _verdict(faster),
    )


def _claim_fteso_lowest(a: Metrics, stat: str, claim: str, unit: str, what: str) -> Claim:
    """The FTESO (the first observer) has the lowest ``stat`` of the observers."""
    values = _observer_stat(a, stat)
    first, *others = list(values)
    return (
        claim,
        ", ".join(f"{k}: {_f(v, unit)}" for k, v in values.items()) + f" ({what})",
        _verdict(all(values[first] < values[k] for k in others)),
    )


def _claim_fteso_accurate(a: Metrics) -> Claim:
    return _claim_fteso_lowest(
        a, "rms_e2", "The FTESO (7) estimates more accurately", " N",
        "RMS of ||e2|| after settling",
    )  # fmt: skip


def _claim_fteso_calm(a: Metrics) -> Claim:
    return _claim_fteso_lowest(
        a, "chattering_per_s", "The FTESO (7) chatters less", " N/s",
        "total variation of tau_d_hat per second",
    )  # fmt: skip


def _claim_settling(a: Metrics, b: Metrics) -> Claim:
    ta, tb = a["settling_time_s"], b["settling_time_s"]
    ok = ta is not None and tb is not None and math.isfinite(ta)
    ok = ok and (not math.isfinite(tb) or ta <= tb) and ta <= 200
    return (
        "(a) settles within 200 s, faster than (b) (about 300 s)",
        f"(a) {_f(ta, ' s')}, (b) {_f(tb, ' s')} (all position errors below 0.5 m for good)",
        _verdict(ok),
    )


def _claim_c_tracks_worse(a: Metrics, c: Metrics) -> Claim:
    return (
        "(c) tracks worse than (a), with oscillations (no disturbance estimate)",
        f"RMS error over the last half: (a) {_f(a['rms_formation_error_m'], ' m')}, "
        f"(c) {_f(c['rms_formation_error_m'], ' m')}; max: (a) "
        f"{_f(a['max_formation_error_m'], ' m')}, (c) {_f(c['max_formation_error_m'], ' m')}",
        _verdict(c["rms_formation_error_m"] > a["rms_formation_error_m"]),
    )


def _claim_cheapest(a: Metrics, b: Metrics, c: Metrics) -> Claim:
    """Judged on the warm controller times (:data:`TIMING_METHOD`), never on compilation."""
    ta, tb, tc = a["controller_time_s"], b["controller_time_s"], c["controller_time_s"]
    paper = PAPER_RUN_TIME_S
    return (
        f"(a) is the cheapest to compute (Table 2: {paper['a']:g} s vs {paper['b']:g} s and "
        f"{paper['c']:g} s)",
        f"controller time of the warm runs (a) {_f(ta, ' s')}, (b) {_f(tb, ' s')}, "
        f"(c) {_f(tc, ' s')}; (b)/(a) = {_f(tb / ta if ta else float('nan'))}, "
        f"(c)/(a) = {_f(tc / ta if ta else float('nan'))}",
        _verdict(ta <= tb and ta <= tc),
    )


def _claim_bounds(present: Mapping[str, Metrics]) -> Claim:
    tau_ok = all(m["max_tau_violation"] == 0.0 for m in present.values())
    return (
        "Forces and moments always remain within the prescribed limits (Fig. 18)",
        "largest excess of tau over (39): "
        + ", ".join(f"({k}) {_f(m['max_tau_violation'], ' N')}" for k, m in present.items())
        + "; of the velocity over (24) (commanded in a, b; realised in c): "
        + ", ".join(f"({k}) {_f(m['max_velocity_violation'], ' m/s')}" for k, m in present.items()),
        "holds for tau" if tau_ok else "does not hold",
    )


def _claim_literal(a: Metrics, lit: Metrics) -> Claim:
    diverges = (not lit["complete"]) or lit["max_formation_error_m"] > 1.0
    return (
        'docs/decisions.md "Inner loop": Table 1 as printed (R_i2 = 0.1) makes the cascade diverge',
        f"paper-literal: complete {lit['complete']}, "
        f"settling {_f(lit['settling_time_s'], ' s')}, "
        f"RMS error over the last half {_f(lit['rms_formation_error_m'], ' m')}, max "
        f"{_f(lit['max_formation_error_m'], ' m')}; default (R_i2 = 1e-4): settling "
        f"{_f(a['settling_time_s'], ' s')}, RMS {_f(a['rms_formation_error_m'], ' m')}",
        "holds" if diverges else "does not hold here: it converges, more slowly",
    )


def _claim_collision(ca: Mapping[str, Any]) -> Claim:
    parts = [
        f"({sch}) with CA {row['seeds_below_r_s_with']}/{ca['n_seeds']} seeds below r_s "
        f"(worst {_f(row['worst_min_distance_with_m'], ' m')}); without CA "
        f"{row['seeds_below_r_s_without']}/{ca['n_seeds']} (worst "
        f"{_f(row['worst_min_distance_without_m'], ' m')})"
        for sch, row in ca["schemes"].items()
    ]
    ok = all(row["seeds_below_r_s_with"] == 0 for row in ca["schemes"].values())
    return (
        "With collision avoidance no pair comes closer than r_s = 3 m",
        "; ".join(parts),
        _verdict(ok),
    )


def _claims(metrics: Mapping[str, Metrics], ca: Mapping[str, Any] | None) -> list[Claim]:
    """The paper's claims of Section 4 against what was measured, those the runs can judge."""
    a, b, c, lit = (metrics.get(k) for k in ("a", "b", "c", "literal"))
    out: list[Claim] = []
    if a is not None and a.get("observers"):
        out += [_claim_fteso_faster(a), _claim_fteso_accurate(a), _claim_fteso_calm(a)]
    if a is not None and b is not None:
        out.append(_claim_settling(a, b))
    if a is not None and c is not None:
        out.append(_claim_c_tracks_worse(a, c))
    if a is not None and b is not None and c is not None:
        out.append(_claim_cheapest(a, b, c))
    present = {k: metrics[k] for k in ("a", "b", "c") if k in metrics}
    if present:
        out.append(_claim_bounds(present))
    if a is not None and lit is not None:
        out.append(_claim_literal(a, lit))
    if ca is not None:
        out.append(_claim_collision(ca))
    return out


# -- tables -------------------------------------------------------------------------------
def _timing_rows(
    metrics: Mapping[str, Metrics], timings: Mapping[str, Mapping[str, float]] | None = None
) -> list[dict[str, Any]]:
    """Rows of the Table 2 analogue; ``timings`` adds each run's first (cold) wall time."""
    rows = []
    for sch in ("a", "b", "c"):
        m = metrics.get(sch)
        if m is None:
            continue
        wall = m["wall_time_s"]
        row: dict[str, Any] = {
            "scheme": sch,
            SIMULATED_COLUMN: m["duration_s"],
            WALL_COLUMN: wall,
            "controller [s]": m["controller_time_s"],
            "QP solves": m["qp_solves"],
            "QP mean [µs]": 1e6 * m["qp_time_mean_s"],
            "QP p99 [µs]": 1e6 * m["qp_time_p99_s"],
            "real-time factor": m["duration_s"] / wall if wall else None,
        }
        timing = (timings or {}).get(sch)
        if timing is not None:
            row["first run wall [s]"] = timing["first_run_wall_time_s"]
        rows.append(row | {PAPER_COLUMN: PAPER_RUN_TIME_S[sch]})
    return rows


def _compilation_note(timings: Mapping[str, Mapping[str, float]]) -> str:
    """How the Table 2 runs were timed, and the compilation time on a line of its own."""
    parts = ", ".join(f"({k}) {v['compilation_s']:.2f} s" for k, v in timings.items())
    line = f"**Compilation and cache loading** (first run minus warm run): {parts}."
    return f"{TIMING_METHOD}\n\n{line}" if timings else TIMING_METHOD


def _observer_rows(metrics: Mapping[str, Any]) -> list[dict[str, Any]]:
    """One row per observer; "between jumps": end-of-period samples (docs/metrics.md)."""
    return [
        {
            "observer": name,
            "settling [s]": row["settling_time_s"],
            "RMS e2 [N]": row["rms_e2"],
            "max e2 after settling [N]": row["max_e2_after_settling"],
            "chattering [N/s]": row["chattering_per_s"],
            "settling between jumps [s]": row.get("settling_time_s_between_jumps"),
            "RMS e2 between jumps [N]": row.get("rms_e2_between_jumps"),
        }
        for name, row in metrics.get("observers", {}).items()
    ]


def _figures(out: Path, ds: Mapping[str, xr.Dataset]) -> list[tuple[str, str]]:
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    figs: list[tuple[str, str]] = []

    def add(title: str, path: Path) -> None:
        figs.append((title, str(path.relative_to(out))))

    schemes = {k: ds[k] for k in ("a", "b", "c") if k in ds}
    if "a" in ds:
        add(
            "Fig. 4: compound disturbance estimation errors",
            plots.observer_errors(ds["a"], fig_dir / "fig04_observer_errors.png"),
        )
    if "a" in ds and "a_no_ca" in ds:
        add(
            "Fig. 5: 3-D trajectories without (top) and with (bottom) collision avoidance",
            plots.trajectories_3d_collision(
                ds["a_no_ca"], ds["a"], fig_dir / "fig05_trajectories_ca.png"
            ),
        )
        add(
            "Fig. 6: pairwise distances without (top) and with (bottom) collision avoidance",
            plots.pair_distances(ds["a_no_ca"], ds["a"], fig_dir / "fig06_pair_distances.png"),
        )
    if schemes:
        names = ["x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r"]
        for n, path in enumerate(plots.all_state_figures(schemes, fig_dir)):
            add(f"Fig. {7 + n}: state {names[n]} under schemes (a), (b), (c)", path)
        add(
            "Fig. 17: 3-D trajectories per scheme",
            plots.trajectories_per_scheme(schemes, fig_dir / "fig17_trajectories.png"),
        )
        add(
            "Fig. 18: forces and moments of AUV1 per scheme",
            plots.forces(schemes, fig_dir / "fig18_forces.png"),
        )
        add(
            "Formation position errors",
            plots.formation_errors(schemes, fig_dir / "formation_errors.png"),
        )
        add("QP solve times", plots.solve_times(schemes, fig_dir / "solve_times.png"))
    if "literal" in ds and "a" in ds:
        add(
            "paper-literal (R_i2 = 0.1) beside the default: position errors",
            plots.formation_errors(
                {"a": ds["a"], "literal": ds["literal"]}, fig_dir / "literal_errors.png"
            ),
        )
    return figs


# -- the pipeline -------------------------------------------------------------------------
class _Finished(NamedTuple):
    datasets: dict[str, xr.Dataset]
    metrics: dict[str, dict[str, Any]]
    timings: dict[str, dict[str, float]]


def _load_finished(out: Path, opts: ReproduceOptions) -> tuple[_Finished, list[RunSpec]]:
    """Runs already on disk with the requested duration (and, Table 2, a warm timing)."""
    done = _Finished({}, {}, {})
    todo = []
    for spec in RUNS:
        run_dir = out / "runs" / spec.name
        have = (run_dir / "metrics.json").exists() and (run_dir / "result.nc").exists()
        if have and (not spec.timed or (run_dir / TIMING_FILE).exists()):
            ds, m = load_result(run_dir)
            if m.get("requested_duration_s") == opts.duration:
                done.datasets[spec.name], done.metrics[spec.name] = ds, m
                if spec.timed:
                    text = (run_dir / TIMING_FILE).read_text(encoding="utf-8")
                    done.timings[spec.name] = json.loads(text)
                continue
        todo.append(spec)
    return done, todo


def _result(future: Future[RunResult], interrupted: threading.Event) -> RunResult:
    """The run of ``future``; KeyboardInterrupt if Ctrl-C stopped it (or its worker)."""
    try:
        run = future.result()
    except Exception:
        # a worker hit by the same Ctrl-C may fail in odd ways (e.g. inside numba)
        if interrupted.is_set():
            raise KeyboardInterrupt from None
        raise
    if _interrupted(run):
        raise KeyboardInterrupt
    return run


def _time_warm(
    pool: ProcessPoolExecutor,
    out: Path,
    specs: list[RunSpec],
    done: _Finished,
    texts: Mapping[str, str],
    opts: ReproduceOptions,
    interrupted: threading.Event,
) -> None:
    """The Table 2 runs again, one at a time and warm (:data:`TIMING_METHOD`)."""
    for spec in specs:
        first = done.metrics[spec.name]
        if not first["complete"]:
            continue
        future = pool.submit(_warm_run, spec, texts[spec.scenario], opts.duration)
        run = _result(future, interrupted)
        write_run(run, out / "runs" / spec.name)
        done.datasets[spec.name], done.metrics[spec.name] = run.dataset, run.metrics
        warm_wall, first_wall = run.metrics["wall_time_s"], first["wall_time_s"]
        timing = {
            "first_run_wall_time_s": first_wall,
            "warm_run_wall_time_s": warm_wall,
            "compilation_s": max(first_wall - warm_wall, 0.0),
        }
        write_json(out / "runs" / spec.name / TIMING_FILE, timing)
        done.timings[spec.name] = timing
        if interrupted.is_set():  # the KeyboardInterrupt was swallowed by a callback
            raise KeyboardInterrupt


def _run_todo(
    out: Path,
    todo: list[RunSpec],
    done: _Finished,
    opts: ReproduceOptions,
    progress: Callable[[str, int, int], None] | None,
) -> None:
    """Run ``todo`` in worker processes, writing each run as soon as it is finished, then
    time the Table 2 runs among them warm (:func:`_time_warm`)."""
    texts = {name: scenario_to_yaml(builtin_scenario(name)) for name in ("paper", "paper-literal")}
    total, finished = len(RUNS), len(RUNS) - len(todo)
    if progress is not None:
        progress("runs", finished, total)
    pool = ProcessPoolExecutor(max_workers=max(1, opts.workers))
    futures = {
        spec.name: pool.submit(_run_spec, spec, texts[spec.scenario], opts.duration)
        for spec in todo
    }
    with interrupt_flag() as interrupted:
        try:
            for spec in todo:
                run = _result(futures[spec.name], interrupted)
                write_run(run, out / "runs" / spec.name)
                done.datasets[spec.name], done.metrics[spec.name] = run.dataset, run.metrics
                finished += 1
                if progress is not None:
                    progress("runs", finished, total)
                if interrupted.is_set():  # the KeyboardInterrupt was swallowed by a callback
                    raise KeyboardInterrupt
            timed = [spec for spec in todo if spec.timed]
            _time_warm(pool, out, timed, done, texts, opts, interrupted)
        except KeyboardInterrupt:
            # Ctrl-C: start nothing new, let the running runs end (a Ctrl-C reaches the
            # workers too and stops them), keep every run that finished, and stop.
            pool.shutdown(wait=True, cancel_futures=True)
            for spec in todo:
                if spec.name not in done.datasets:
                    _write_if_finished(futures[spec.name], out / "runs" / spec.name)
            raise
    pool.shutdown()


def _notes(opts: ReproduceOptions, seed: int) -> list[str]:
    return [
        "Scenario `paper` follows docs/decisions.md: inner weight R_i2 = 1e-4 instead of "
        'Table 1\'s 0.1 ("Inner loop"; the `literal` run shows what 0.1 does here), J along '
        "the previous plan and mutual-midpoint collision half-planes with a 0.2 m margin "
        '("Outer loop"), C(nu) frozen in Fossen\'s omega form ("Vehicle").',
        f"Main runs: {opts.duration:g} s each, {opts.workers} at a time on this machine, each "
        "single-threaded; the wall and controller times are therefore per-core figures.",
        f"Default seed {seed}: chosen because without collision avoidance some pair comes "
        "closer than r_s (see the `a_no_ca` run), so Figures 5-6 show the difference.",
    ]


def reproduce(
    out: str | Path,
    *,
    options: ReproduceOptions | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> Path:
    """Run every experiment of Section 4 and write results, figures and the report.

    Parameters
    ----------
    out
        Output directory (created).
    options
        Durations, seeds and workers; :meth:`ReproduceOptions.quick` for a smoke test.
    progress
        Called as ``progress(stage, done, total)``.

    Returns
    -------
    Path
        The report's HTML file.
    """
    opts = options or ReproduceOptions()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    done, todo = _load_finished(out, opts)
    _run_todo(out, todo, done, opts, progress)
    paper = builtin_scenario("paper")
    ca = collision_check(
        paper,
        seeds=tuple(range(opts.check_seeds)),
        duration=opts.check_duration,
        workers=opts.workers,
        progress=None if progress is None else (lambda d, t: progress("collision check", d, t)),
    )
    write_json(out / "collision_check.json", ca)
    runs = {
        spec.name: RunArtifacts(
            label=spec.label,
            dataset=done.datasets[spec.name],
            metrics=done.metrics[spec.name],
            result_path=f"runs/{spec.name}/result.nc",
            metrics_path=f"runs/{spec.name}/metrics.json",
        )
        for spec in RUNS
        if spec.name in done.datasets
    }
    inputs = ReportInputs(
        title="auvdmpc: reproduction of Zhang et al. (2023), Section 4",
        scenario_yaml=scenario_to_yaml(paper),
        runs=runs,
        observer_table=_observer_rows(done.metrics.get("a", {})),
        timing_table=_timing_rows(done.metrics, done.timings),
        timing_note=_compilation_note(done.timings),
        ca_check=ca,
        claims=_claims(done.metrics, ca),
        figures=_figures(out, done.datasets),
        notes=_notes(opts, paper.seed),
    )
    _md, html = write_report(out, inputs)
    return html
