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
"""

from __future__ import annotations

import math
import signal
import threading
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import xarray as xr

from auvdmpc import plots
from auvdmpc.config import Scenario, builtin_scenario, parse_scenario, scenario_to_yaml
from auvdmpc.experiments.collision_check import collision_check
from auvdmpc.experiments.runner import RunResult, simulate, write_run
from auvdmpc.report import ReportInputs, RunArtifacts, write_report
from auvdmpc.results import load_result, write_json

#: The paper's MATLAB run times for 600 s of simulated time (Table 2).
PAPER_RUN_TIME_S = {"a": 11.75, "b": 57.91, "c": 43.62}


@dataclass(frozen=True)
class RunSpec:
    """One run of the reproduction."""

    name: str
    label: str
    scenario: str
    scheme: str
    collision: bool


RUNS = (
    RunSpec("a", "(a) FTESO + dual-loop DMPC + Laguerre", "paper", "a", True),
    RunSpec("b", "(b) FTESO + dual-loop DMPC", "paper", "b", True),
    RunSpec("c", "(c) standard DMPC, no observer", "paper", "c", True),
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


@contextmanager
def _interrupt_flag() -> Iterator[threading.Event]:
    """An event set by Ctrl-C (SIGINT), which still raises KeyboardInterrupt as usual.

    Python drops a KeyboardInterrupt raised inside a callback (a weakref or ctypes one, such
    as numba's compiler uses), so the event tells that Ctrl-C was pressed even then.
    """
    hit = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield hit  # signals reach only the main thread
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        hit.set()
        signal.default_int_handler(signum, frame)

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield hit
    finally:
        signal.signal(signal.SIGINT, previous)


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


def _claims(
    metrics: Mapping[str, Mapping[str, Any]], ca: Mapping[str, Any] | None
) -> list[tuple[str, str, str]]:
    """The paper's claims of Section 4 against what was measured (never tuned to agree)."""

    def f(x: Any, unit: str = "", digits: int = 3) -> str:
        if x is None or (isinstance(x, float) and not math.isfinite(x)):
            return "never"
        return f"{x:.{digits}g}{unit}"

    out: list[tuple[str, str, str]] = []
    a, b, c = metrics.get("a"), metrics.get("b"), metrics.get("c")
    if a is not None and a.get("observers"):
        obs = a["observers"]
        names = list(obs)
        st = {k: obs[k]["settling_time_s"] for k in names}
        rms = {k: obs[k]["rms_e2"] for k in names}
        chat = {k: obs[k]["chattering_per_s"] for k in names}
        first = names[0]
        faster = math.isfinite(st[first]) and all(
            (not math.isfinite(st[k])) or st[first] < st[k] for k in names[1:]
        )
        out.append(
            (
                "The FTESO (7) converges faster than the ESO (67) and the FTESO (68) (Fig. 4)",
                ", ".join(f"{k}: {f(st[k], ' s')}" for k in names) + " (5 %-of-peak settling)",
                "holds" if faster else "does not hold",
            )
        )
        acc = all(rms[first] < rms[k] for k in names[1:])
        out.append(
            (
                "The FTESO (7) estimates more accurately",
                ", ".join(f"{k}: {f(rms[k], ' N')}" for k in names)
                + " (RMS of ||e2|| after settling)",
                "holds" if acc else "does not hold",
            )
        )
        calm = all(chat[first] < chat[k] for k in names[1:])
        out.append(
            (
                "The FTESO (7) chatters less",
                ", ".join(f"{k}: {f(chat[k], ' N/s')}" for k in names)
                + " (total variation of tau_d_hat per second)",
                "holds" if calm else "does not hold",
            )
        )
    if a is not None and b is not None:
        ta, tb = a["settling_time_s"], b["settling_time_s"]
        ok = (
            ta is not None
            and tb is not None
            and math.isfinite(ta)
            and (not math.isfinite(tb) or ta <= tb)
        )
        out.append(
            (
                "(a) settles within 200 s, faster than (b) (about 300 s)",
                f"(a) {f(ta, ' s')}, (b) {f(tb, ' s')} (all position errors below 0.5 m for good)",
                "holds" if ok and ta <= 200 else "does not hold",
            )
        )
    if a is not None and c is not None:
        out.append(
            (
                "(c) tracks worse than (a), with oscillations (no disturbance estimate)",
                f"RMS error over the last half: (a) {f(a['rms_formation_error_m'], ' m')}, "
                f"(c) {f(c['rms_formation_error_m'], ' m')}; max: (a) "
                f"{f(a['max_formation_error_m'], ' m')}, (c) {f(c['max_formation_error_m'], ' m')}",
                "holds"
                if c["rms_formation_error_m"] > a["rms_formation_error_m"]
                else "does not hold",
            )
        )
    if a is not None and b is not None and c is not None:
        ca_, cb, cc = a["controller_time_s"], b["controller_time_s"], c["controller_time_s"]
        out.append(
            (
                "(a) is the cheapest to compute (Table 2: 11.75 s vs 57.91 s and 43.62 s)",
                f"controller time (a) {f(ca_, ' s')}, (b) {f(cb, ' s')}, (c) {f(cc, ' s')}; "
                f"(b)/(a) = {f(cb / ca_ if ca_ else float('nan'))}",
                "holds" if ca_ <= cb and ca_ <= cc else "does not hold",
            )
        )
    present = {k: metrics[k] for k in ("a", "b", "c") if k in metrics}
    if present:
        tau_ok = all(m["max_tau_violation"] == 0.0 for m in present.values())
        out.append(
            (
                "Forces and moments always remain within the prescribed limits (Fig. 18)",
                "largest excess of tau over (39): "
                + ", ".join(f"({k}) {f(m['max_tau_violation'], ' N')}" for k, m in present.items())
                + "; of the velocity over (24) (commanded in a, b; realised in c): "
                + ", ".join(
                    f"({k}) {f(m['max_velocity_violation'], ' m/s')}" for k, m in present.items()
                ),
                "holds for tau" if tau_ok else "does not hold",
            )
        )
    lit = metrics.get("literal")
    if a is not None and lit is not None:
        out.append(
            (
                "PAPER_NOTES: Table 1 as printed (R_i2 = 0.1) makes the cascade diverge",
                f"paper-literal: complete {lit['complete']}, "
                f"settling {f(lit['settling_time_s'], ' s')}, "
                f"RMS error over the last half {f(lit['rms_formation_error_m'], ' m')}, max "
                f"{f(lit['max_formation_error_m'], ' m')}; default (R_i2 = 1e-4): settling "
                f"{f(a['settling_time_s'], ' s')}, RMS {f(a['rms_formation_error_m'], ' m')}",
                "holds"
                if (not lit["complete"]) or lit["max_formation_error_m"] > 1.0
                else "does not hold here: it converges, more slowly",
            )
        )
    if ca is not None:
        s = ca["schemes"]
        parts = []
        ok = True
        for sch, row in s.items():
            parts.append(
                f"({sch}) with CA {row['seeds_below_r_s_with']}/{ca['n_seeds']} seeds below r_s "
                f"(worst {f(row['worst_min_distance_with_m'], ' m')}); without CA "
                f"{row['seeds_below_r_s_without']}/{ca['n_seeds']} (worst "
                f"{f(row['worst_min_distance_without_m'], ' m')})"
            )
            ok = ok and row["seeds_below_r_s_with"] == 0
        out.append(
            (
                "With collision avoidance no pair comes closer than r_s = 3 m",
                "; ".join(parts),
                "holds" if ok else "does not hold",
            )
        )
    return out


def _timing_rows(metrics: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    for sch in ("a", "b", "c"):
        m = metrics.get(sch)
        if m is None:
            continue
        rows.append(
            {
                "scheme": sch,
                "simulated_time_s": m["duration_s"],
                "wall_time_s": m["wall_time_s"],
                "controller_time_s": m["controller_time_s"],
                "qp_solves": m["qp_solves"],
                "qp_time_mean_us": 1e6 * m["qp_time_mean_s"],
                "qp_time_p99_us": 1e6 * m["qp_time_p99_s"],
                "real_time_factor": m["duration_s"] / m["wall_time_s"]
                if m["wall_time_s"]
                else None,
                "paper_matlab_run_time_s": PAPER_RUN_TIME_S[sch],
            }
        )
    return rows


def _observer_rows(metrics: Mapping[str, Any]) -> list[dict[str, Any]]:
    """One row per observer; ``*_between_jumps``: end-of-period samples (docs/metrics.md)."""
    return [
        {
            "observer": name,
            "settling_time_s": row["settling_time_s"],
            "rms_e2_N": row["rms_e2"],
            "max_e2_after_settling_N": row["max_e2_after_settling"],
            "chattering_N_per_s": row["chattering_per_s"],
            "settling_time_between_jumps_s": row.get("settling_time_s_between_jumps"),
            "rms_e2_between_jumps_N": row.get("rms_e2_between_jumps"),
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
    texts = {name: scenario_to_yaml(builtin_scenario(name)) for name in ("paper", "paper-literal")}
    datasets: dict[str, xr.Dataset] = {}
    metrics: dict[str, dict[str, Any]] = {}
    todo = []
    for spec in RUNS:
        run_dir = out / "runs" / spec.name
        if (run_dir / "metrics.json").exists() and (run_dir / "result.nc").exists():
            ds, m = load_result(run_dir)
            if m.get("requested_duration_s") == opts.duration:
                datasets[spec.name], metrics[spec.name] = ds, m
                continue
        todo.append(spec)
    total = len(RUNS)
    done = total - len(todo)
    if progress is not None:
        progress("runs", done, total)
    pool = ProcessPoolExecutor(max_workers=max(1, opts.workers))
    futures = {
        spec.name: pool.submit(_run_spec, spec, texts[spec.scenario], opts.duration)
        for spec in todo
    }
    with _interrupt_flag() as interrupted:
        try:
            for spec in todo:
                try:
                    run = futures[spec.name].result()
                except Exception:
                    # a worker hit by the same Ctrl-C may fail in odd ways (e.g. inside numba)
                    if interrupted.is_set():
                        raise KeyboardInterrupt from None
                    raise
                if _interrupted(run):
                    raise KeyboardInterrupt
                write_run(run, out / "runs" / spec.name)
                datasets[spec.name], metrics[spec.name] = run.dataset, run.metrics
                done += 1
                if progress is not None:
                    progress("runs", done, total)
                if interrupted.is_set():  # the KeyboardInterrupt was swallowed by a callback
                    raise KeyboardInterrupt
        except KeyboardInterrupt:
            # Ctrl-C: start nothing new, let the running runs end (a Ctrl-C reaches the
            # workers too and stops them), keep every run that finished, and stop.
            pool.shutdown(wait=True, cancel_futures=True)
            for spec in todo:
                if spec.name not in datasets:
                    _write_if_finished(futures[spec.name], out / "runs" / spec.name)
            raise
    pool.shutdown()

    paper: Scenario = builtin_scenario("paper")
    ca_path = out / "collision_check.json"
    ca = collision_check(
        paper,
        seeds=tuple(range(opts.check_seeds)),
        duration=opts.check_duration,
        workers=opts.workers,
        progress=None if progress is None else (lambda d, t: progress("collision check", d, t)),
    )
    write_json(ca_path, ca)

    figures = _figures(out, datasets)
    runs = {
        spec.name: RunArtifacts(
            label=spec.label,
            dataset=datasets[spec.name],
            metrics=metrics[spec.name],
            result_path=f"runs/{spec.name}/result.nc",
            metrics_path=f"runs/{spec.name}/metrics.json",
        )
        for spec in RUNS
        if spec.name in datasets
    }
    notes = [
        "Scenario `paper` follows PAPER_NOTES.md: inner weight R_i2 = 1e-4 instead of Table 1's "
        "0.1 (PAPER_NOTES reports that 0.1 made a prototype's cascade diverge; the `literal` run "
        "shows what it does here), J along the previous plan, mutual-midpoint collision "
        "half-planes with a 0.2 m margin, C(nu) frozen in Fossen's omega form.",
        f"Main runs: {opts.duration:g} s each, {opts.workers} at a time on this machine, each "
        "single-threaded; the wall and controller times are therefore per-core figures.",
        f"Default seed {paper.seed}: chosen because without collision avoidance some pair comes "
        "closer than r_s (see the `a_no_ca` run), so Figures 5-6 show the difference.",
    ]
    inputs = ReportInputs(
        title="auvdmpc: reproduction of Zhang et al. (2023), Section 4",
        scenario_yaml=texts["paper"],
        runs=runs,
        observer_table=_observer_rows(metrics.get("a", {})),
        timing_table=_timing_rows(metrics),
        ca_check=ca,
        claims=_claims(metrics, ca),
        figures=figures,
        notes=notes,
    )
    _md, html = write_report(out, inputs)
    return html
