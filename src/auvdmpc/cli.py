"""The ``auvdmpc`` command line.

Subcommands are registered in one place, :data:`SUBCOMMANDS`: each entry is a function
that adds its parser to the subparsers and sets ``handler`` (a function of the parsed
arguments returning the exit status). To add ``run``, write ``_register_run`` and
``_run`` and append ``_register_run`` to :data:`SUBCOMMANDS`.

Exit status: 0 success; 2 invalid input (usage, scenario, unreadable file), with one line
``error: <message>`` on stderr and never a traceback; 3 a run that stopped early (its
partial results are written, marked incomplete, and the reason is printed); 1 an
unexpected internal error, also reported on one line; 4 ``check-collisions`` found a
run with collision avoidance closer than r_s; 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from auvdmpc import __version__
from auvdmpc.config import (
    COLLISION_FORMS,
    Scenario,
    ScenarioError,
    builtin_scenario,
    builtin_scenario_names,
    builtin_scenario_text,
    load_scenario,
)
from auvdmpc.mpc.qp import SolverUnavailable
from auvdmpc.scheme import Scheme

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_INCOMPLETE = 3
EXIT_CHECK_FAILED = 4
EXIT_INTERRUPTED = 130

Handler = Callable[[argparse.Namespace], int]


class _UsageError(Exception):
    """A command-line usage error (reported as input error, exit status 2)."""


class _ParserExit(Exception):
    """argparse finished early on purpose (``--help``, ``--version``)."""

    def __init__(self, status: int):
        super().__init__(status)
        self.status = status


#: The scheme letters the CLI accepts (plain strings, so argparse names them plainly).
SCHEME_LETTERS = tuple(s.value for s in Scheme)


class _Parser(argparse.ArgumentParser):
    """ArgumentParser that raises instead of exiting, so ``main`` returns the status."""

    def error(self, message: str) -> NoReturn:
        raise _UsageError(f"{message} (see '{self.prog} --help')")

    def exit(self, status: int = 0, message: str | None = None) -> NoReturn:
        if message:
            sys.stderr.write(message)
        raise _ParserExit(status)


# -- validate ------------------------------------------------------------------------------
def _validate(args: argparse.Namespace) -> int:
    scenario = load_scenario(Path(args.file))
    print(
        f"OK: {scenario.name} ({scenario.n_auv} AUVs, scheme {scenario.scheme}, "
        f"{scenario.duration:g} s)"
    )
    return EXIT_OK


def _register_validate(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    parser = subparsers.add_parser(
        "validate",
        help="check a scenario file",
        description="Validate a scenario YAML file; print a one-line summary.",
    )
    parser.add_argument("file", help="scenario YAML file")
    parser.set_defaults(handler=_validate)


# -- scenario ------------------------------------------------------------------------------
def _scenario_show(args: argparse.Namespace) -> int:
    sys.stdout.write(builtin_scenario_text(args.name))
    return EXIT_OK


def _scenario_list(args: argparse.Namespace) -> int:
    for name in builtin_scenario_names():
        print(name)
    return EXIT_OK


def _register_scenario(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    parser = subparsers.add_parser(
        "scenario", help="builtin scenarios", description="List or print builtin scenarios."
    )
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    show = actions.add_parser(
        "show",
        help="print a builtin scenario's YAML",
        description="Print the YAML of a builtin scenario (to copy and edit).",
    )
    show.add_argument("name", help="builtin scenario name (see 'auvdmpc scenario list')")
    show.set_defaults(handler=_scenario_show)
    listing = actions.add_parser("list", help="list builtin scenarios")
    listing.set_defaults(handler=_scenario_list)


# -- progress ------------------------------------------------------------------------------
class _Progress:
    """A rich progress bar on stderr (nothing at all with ``quiet``).

    With ``redraw_in_background`` rich redraws from its own thread (10 times a second),
    for commands whose work runs in other processes. Commands that simulate in this
    process use ``False``: the drawing thread then does not exist, the bar is redrawn on
    updates at most every :attr:`REDRAW_S`, and updates in between (the closed loop
    reports every period) return at once. The thread's wake-ups made the closed loop's
    plant 1.5 times slower in ``auvdmpc bench`` (0.068-0.081 against 0.046 s per paper run).
    """

    REDRAW_S = 0.1

    def __init__(self, quiet: bool, redraw_in_background: bool = True) -> None:
        self._quiet = quiet
        self._background = redraw_in_background
        self._bar: Any = None
        self._tasks: dict[str, Any] = {}
        self._last_redraw = -float("inf")

    def __enter__(self) -> _Progress:
        if not self._quiet:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TimeElapsedColumn, TimeRemainingColumn

            self._bar = Progress(
                "[progress.description]{task.description}",
                BarColumn(),
                "{task.completed}/{task.total}",
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=False,
                auto_refresh=self._background,
            )
            self._bar.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)

    def update(self, stage: str, done: int, total: int) -> None:
        if self._bar is None:
            return
        now = time.monotonic()
        if (
            not self._background
            and stage in self._tasks
            and done < total
            and now - self._last_redraw < self.REDRAW_S
        ):
            return
        if stage not in self._tasks:
            self._tasks[stage] = self._bar.add_task(stage, total=total)
        self._bar.update(self._tasks[stage], completed=done, total=total)
        if not self._background:
            self._last_redraw = now
            self._bar.refresh()


def _scenario_from(arg: str) -> Scenario:
    """A scenario file, or the name of a builtin scenario."""
    if arg in builtin_scenario_names() and not Path(arg).exists():
        return builtin_scenario(arg)
    return load_scenario(Path(arg))


# -- run -----------------------------------------------------------------------------------
def _run(args: argparse.Namespace) -> int:
    from auvdmpc.experiments.runner import simulate, write_run
    from auvdmpc.metrics.comm import comm_summary

    scenario = _scenario_from(args.scenario)
    if args.duration is not None and not args.duration > 0:
        raise _UsageError(f"--duration: expected a time > 0 s, got {args.duration}")
    scheme = args.scheme or scenario.scheme
    out = Path(args.out) if args.out else Path("results") / f"{scenario.name}-{scheme}"
    with _Progress(args.quiet, redraw_in_background=False) as bar:
        run = simulate(
            scenario,
            scheme=args.scheme,
            seed=args.seed,
            duration=args.duration,
            collision=None if args.collision is None else args.collision == "on",
            progress=lambda d, t: bar.update(f"scheme ({scheme})", d, t),
        )
    write_run(run, out)
    m = run.metrics
    if not args.quiet:
        print(
            f"{out}: {m['duration_s']:g} s simulated in {m['wall_time_s']:.2f} s; RMS formation "
            f"error {m['rms_formation_error_m']:.4f} m, min pair distance "
            f"{m['min_pair_distance_m']:.2f} m, QP fallbacks {m['qp_fallbacks']}"
            + (f", relaxed QP solves {n}" if (n := m.get("qp_relaxed_solves", 0)) else "")
        )
        if (link := comm_summary(m)) is not None:
            print(link)
    if args.report:
        from auvdmpc.run_report import report_results

        html = report_results([out])
        if not args.quiet:
            print(f"report: {html}")
    if not run.complete:
        sys.stderr.write(f"error: run incomplete: {m['reason']} (results written to {out})\n")
        # Ctrl-C: the partial results are written (marked incomplete) and the status says so
        return EXIT_INTERRUPTED if run.stop_reason.interrupted else EXIT_INCOMPLETE
    return EXIT_OK


def _add_run_options(parser: _Parser) -> None:
    """The overrides ``run``, ``agent`` and ``fleet`` share (one declaration)."""
    parser.add_argument("--scheme", choices=SCHEME_LETTERS, help="override the scheme")
    parser.add_argument("--seed", type=_non_negative_int, help="override the seed")
    parser.add_argument("--duration", type=float, help="override the duration [s]")
    parser.add_argument("--collision", choices=("on", "off"), help="collision avoidance")


def _register_run(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run one closed-loop simulation",
        description="Run a scenario (file, or builtin name such as 'paper') and write "
        "DIR/result.nc and DIR/metrics.json.",
    )
    parser.add_argument("scenario", help="scenario YAML file or builtin scenario name")
    _add_run_options(parser)
    parser.add_argument("--out", help="output directory (default results/<name>-<scheme>)")
    parser.add_argument(
        "--report", action="store_true", help="also write DIR/figures/ and DIR/report.html"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    parser.set_defaults(handler=_run)


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value


# -- reproduce -----------------------------------------------------------------------------
def _reproduce(args: argparse.Namespace) -> int:
    from auvdmpc.experiments.reproduce import ReproduceOptions, reproduce

    opts = ReproduceOptions.quick() if args.quick else ReproduceOptions()
    if args.workers is not None:
        opts = ReproduceOptions(
            duration=opts.duration,
            check_seeds=opts.check_seeds,
            check_duration=opts.check_duration,
            workers=args.workers,
        )
    with _Progress(args.quiet) as bar:
        html = reproduce(Path(args.out), options=opts, progress=bar.update)
    if not args.quiet:
        print(f"report: {html}")
    return EXIT_OK


def _register_reproduce(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    parser = subparsers.add_parser(
        "reproduce",
        help="every experiment of the paper's Section 4, with figures and report",
        description="Run schemes (a), (b), (c), the observer comparison, collision avoidance "
        "on and off, the paper-literal scenario and the 50-seed collision check; write "
        "figures, report.md and report.html.",
    )
    parser.add_argument("--out", default="results/paper", help="output directory")
    parser.add_argument("--quick", action="store_true", help="short runs (a smoke test)")
    parser.add_argument("--workers", type=_positive_int, help="worker processes (default 2)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=_reproduce)


def _positive_int(text: str) -> int:
    value = _non_negative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


# -- check-collisions ----------------------------------------------------------------------
def _check_collisions(args: argparse.Namespace) -> int:
    from auvdmpc.experiments.collision_check import collision_check
    from auvdmpc.results import write_json

    scenario = _scenario_from(args.scenario)
    with _Progress(args.quiet) as bar:
        result = collision_check(
            scenario,
            seeds=tuple(range(args.seeds)),
            duration=args.duration,
            schemes=tuple(args.schemes),
            workers=args.workers,
            progress=lambda d, t: bar.update("collision check", d, t),
        )
    if args.out:
        write_json(Path(args.out), result)
    r_s = result["r_s"]
    failed = False
    for sch, row in result["schemes"].items():
        print(
            f"scheme ({sch}): with CA {row['seeds_below_r_s_with']}/{result['n_seeds']} seeds "
            f"below r_s = {r_s:g} m (worst {row['worst_min_distance_with_m']:.2f} m); without CA "
            f"{row['seeds_below_r_s_without']}/{result['n_seeds']} "
            f"(worst {row['worst_min_distance_without_m']:.2f} m)"
        )
        failed = failed or row["seeds_below_r_s_with"] > 0
    return EXIT_CHECK_FAILED if failed else EXIT_OK


def _register_check_collisions(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    parser = subparsers.add_parser(
        "check-collisions",
        help="collision avoidance over many random initial conditions",
        description="Run seeds 0..N-1 of a scenario with and without collision avoidance "
        "and count the seeds in which some pair comes closer than r_s. Exit status 4 if any "
        "run WITH collision avoidance does.",
    )
    parser.add_argument("scenario", nargs="?", default="paper", help="file or builtin name")
    parser.add_argument("--seeds", type=_positive_int, default=50, help="number of seeds")
    parser.add_argument("--duration", type=float, default=80.0, help="seconds per run")
    parser.add_argument("--schemes", nargs="+", choices=SCHEME_LETTERS, default=["a", "b"])
    parser.add_argument("--workers", type=_positive_int, default=2, help="worker processes")
    parser.add_argument("--out", help="write every run's numbers to this JSON file")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=_check_collisions)


# -- sweep ---------------------------------------------------------------------------------
def _register_sweep(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    """``auvdmpc sweep SWEEP.yaml --out DIR [--workers N | --scheduler ADDRESS]`` (docs/sweeps.md).

    Exit status 0 when every run has results (runs that stopped early are results), 3 when
    some runs failed (each recorded in ``DIR/runs/<id>/failed.json``), 2 for an invalid
    sweep file or an output folder the workers cannot share.
    """

    def sweep(args: argparse.Namespace) -> int:
        from auvdmpc.config.sweep import load_sweep
        from auvdmpc.experiments.sweep import SweepError, run_sweep

        plan = load_sweep(Path(args.file))
        try:
            with _Progress(args.quiet) as bar:
                outcome = run_sweep(
                    plan,
                    Path(args.out),
                    workers=args.workers,
                    scheduler=args.scheduler,
                    retry_failed=args.retry_failed,
                    progress=lambda d, t: bar.update(f"sweep {plan.name}", d, t),
                )
        except SweepError as exc:
            sys.stderr.write(f"error: {_one_line(str(exc))}\n")
            return EXIT_INPUT
        if not args.quiet:
            print(
                f"{outcome.directory}: {outcome.planned} runs ({outcome.skipped} already done, "
                f"{outcome.executed} run now): {outcome.ok} complete, {outcome.incomplete} "
                f"stopped early, {outcome.failed} failed; summary {outcome.summary_html}"
            )
        if outcome.failed:
            sys.stderr.write(
                f"error: {outcome.failed} of {outcome.planned} runs failed (reasons in "
                "summary.html and runs/<id>/failed.json)\n"
            )
            return EXIT_INCOMPLETE
        return EXIT_OK

    parser = subparsers.add_parser(
        "sweep",
        help="many runs (grid and random draws) on Dask, restartable",
        description="Run a sweep file (docs/sweeps.md) on Dask distributed: a local cluster "
        "by default, or a running scheduler. Writes DIR/runs/<id>/ per run and "
        "DIR/summary.{parquet,csv,html}; started again, it skips finished runs.",
    )
    parser.add_argument("file", help="sweep YAML file")
    parser.add_argument("--out", required=True, help="output folder DIR")
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=_positive_int, help="local worker processes (default: one per core)"
    )
    where.add_argument(
        "--scheduler", metavar="ADDRESS", help="running Dask scheduler, e.g. tcp://host:8786"
    )
    parser.add_argument(
        "--retry-failed", action="store_true", help="run the runs recorded as failed again"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")
    parser.set_defaults(handler=sweep)


# -- bench ---------------------------------------------------------------------------------
def _register_bench(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    """``auvdmpc bench [--quick] [--out FILE]``: the speed benchmark (BENCHMARKS.md).

    Prints one table and writes the whole result as JSON; never asserts a time.
    """

    def bench(args: argparse.Namespace) -> int:
        import dataclasses

        from auvdmpc.experiments.bench import BenchOptions, format_table, run_bench, write_bench

        opts = BenchOptions.quick_run() if args.quick else BenchOptions()
        if args.repeats is not None:
            opts = dataclasses.replace(opts, repeats=args.repeats)
        if args.no_cold_start:
            opts = dataclasses.replace(opts, cold_start=False)
        if args.collision_form is not None:
            opts = dataclasses.replace(opts, collision_form=args.collision_form)
        with _Progress(args.quiet, redraw_in_background=False) as bar:
            result = run_bench(opts, progress=bar.update)
        path = write_bench(result, Path(args.out))
        print(format_table(result))
        print(f"written to {path}")
        return EXIT_OK

    parser = subparsers.add_parser(
        "bench",
        help="speed benchmark: schemes, cvxpy reference, solver floor, scaling, cold start",
        description="Time schemes (a), (b), (c) on the paper scenario, the controllers "
        "against the cvxpy reference on the same states, the time inside the QP solver, "
        "fleets of 4 to 256 AUVs and the first run in a fresh process; print one table "
        "and write it as JSON.",
    )
    parser.add_argument("--quick", action="store_true", help="short runs (checks that it works)")
    parser.add_argument(
        "--out", default="results/bench.json", help="JSON file (default results/bench.json)"
    )
    parser.add_argument("--repeats", type=_positive_int, help="repeats per timing (default 3)")
    parser.add_argument(
        "--no-cold-start", action="store_true", help="skip the fresh-process timings"
    )
    parser.add_argument(
        "--collision-form",
        choices=COLLISION_FORMS,
        help="outer.collision.form of every timed run (default: the scenario's, robust)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=bench)


# -- fleet: agent, export-bag (auvdmpc.fleet, the ``fleet`` extra) --------------------------
def _need_fleet_extra(command: str) -> None:
    """A usage error naming the extra when eclipse-zenoh or rosbags is missing."""
    import importlib.util

    missing = [m for m in ("zenoh", "rosbags") if importlib.util.find_spec(m) is None]
    if missing:
        raise _UsageError(
            f"auvdmpc {command} needs the fleet extra ({', '.join(missing)} missing): "
            "pip install 'auvdmpc[fleet]'"
        )


def _agent(args: argparse.Namespace) -> int:
    _need_fleet_extra("agent")
    from auvdmpc.experiments.runner import apply_run_options
    from auvdmpc.fleet.node import build_onboard, serve
    from auvdmpc.fleet.session import parse_endpoint, validate_fleet_name

    try:
        connect = parse_endpoint(args.connect)
        fleet = validate_fleet_name(args.fleet)
    except ValueError as exc:
        raise _UsageError(f"--connect/--fleet: {exc}") from None
    scenario = apply_run_options(
        _scenario_from(args.scenario), scheme=args.scheme, seed=args.seed, duration=args.duration
    )
    if not 1 <= args.auv <= scenario.n_auv:
        raise _UsageError(f"--auv: expected 1..{scenario.n_auv}, got {args.auv}")
    onboard = build_onboard(
        scenario,
        args.auv - 1,
        scheme=args.scheme,
        collision=None if args.collision is None else args.collision == "on",
    )
    result = serve(onboard, connect=connect, fleet=fleet, startup_timeout=args.startup_timeout)
    if not result.world_seen:
        sys.stderr.write(
            f"error: no world at {connect} within {args.startup_timeout:g} s (fleet {fleet!r})\n"
        )
        return EXIT_INCOMPLETE
    if not args.quiet:
        dropped = sum(result.drops.values())
        print(f"auv{args.auv}: {result.periods} periods, {dropped} payloads dropped")
    return EXIT_OK


def _register_agent(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    parser = subparsers.add_parser(
        "agent",
        help="one vehicle's controller as a process (Zenoh; the fleet extra)",
        description="Run AUV I's observer and controllers (auvdmpc.agent.Agent) as a "
        "process that talks to the world over Zenoh (docs/protocol.md); exits when the "
        "world ends. Scenario options must match the world's.",
    )
    parser.add_argument("scenario", help="scenario YAML file or builtin scenario name")
    parser.add_argument("--auv", type=_positive_int, required=True, help="AUV number (1..N)")
    parser.add_argument("--connect", required=True, help="the world's endpoint tcp/HOST:PORT")
    parser.add_argument("--fleet", default="auvdmpc", help="fleet name (key prefix)")
    _add_run_options(parser)
    parser.add_argument(
        "--startup-timeout", type=float, default=30.0, help="give up without a world [s]"
    )
    parser.add_argument("--quiet", action="store_true", help="no summary at exit")
    parser.set_defaults(handler=_agent)


def _vehicle_at(text: str) -> tuple[int, float]:
    """``I@T`` (AUV number, time in s) -> (0-based index, time)."""
    auv, sep, t = text.partition("@")
    try:
        value = (int(auv) - 1, float(t))
    except ValueError:
        value = (-1, -1.0)
    if not sep or value[0] < 0 or not value[1] >= 0:
        raise argparse.ArgumentTypeError(f"expected AUV@TIME such as 2@60, got {text!r}")
    return value


def _fleet(args: argparse.Namespace) -> int:
    _need_fleet_extra("fleet")
    from auvdmpc.experiments.runner import apply_run_options, write_run
    from auvdmpc.fleet.run import FleetStartError, run_fleet
    from auvdmpc.fleet.session import parse_endpoint, validate_fleet_name
    from auvdmpc.fleet.world import FleetOptions, Mode, validate_options

    if args.duration is not None and not args.duration > 0:
        raise _UsageError(f"--duration: expected a time > 0 s, got {args.duration}")
    if args.speed is not None and not args.realtime:
        raise _UsageError("--speed: only with --realtime")
    scenario = apply_run_options(
        _scenario_from(args.scenario), scheme=args.scheme, seed=args.seed, duration=args.duration
    )
    try:
        fleet = validate_fleet_name(args.fleet)
        endpoint = None if args.listen is None else parse_endpoint(args.listen)
        opts = FleetOptions(
            mode=Mode.REALTIME if args.realtime else Mode.LOCKSTEP,
            speed=1.0 if args.speed is None else args.speed,
            kill=tuple(args.kill),
            restart=tuple(args.restart),
            startup_timeout=args.startup_timeout,
            on_miss=args.on_miss,
        )
        opts = validate_options(opts, scenario.n_auv)
    except ValueError as exc:
        raise _UsageError(str(exc)) from None
    out = Path(args.out)
    try:
        run = run_fleet(
            scenario,
            collision=None if args.collision is None else args.collision == "on",
            options=opts,
            fleet=fleet,
            endpoint=endpoint,
            log_dir=out / "agents",
        )
    except FleetStartError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return EXIT_INCOMPLETE
    write_run(run, out)
    m = run.metrics
    if not args.quiet:
        misses = sum(a["deadline_misses"] for a in m["fleet"]["agents"])
        print(
            f"{out}: {m['duration_s']:g} s simulated ({opts.mode.value}) in "
            f"{m['wall_time_s']:.2f} s; RMS formation error {m['rms_formation_error_m']:.4f} m, "
            f"min pair distance {m['min_pair_distance_m']:.2f} m, deadline misses {misses}"
        )
    if not run.complete:
        sys.stderr.write(f"error: run incomplete: {m['reason']} (results written to {out})\n")
        return EXIT_INTERRUPTED if str(m["reason"]).startswith("interrupted") else EXIT_INCOMPLETE
    return EXIT_OK


def _register_fleet(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    parser = subparsers.add_parser(
        "fleet",
        help="the world and one agent process per vehicle over Zenoh (the fleet extra)",
        description="Run a scenario with every vehicle's controller in its own process "
        "(auvdmpc agent) on loopback; write DIR/result.nc and DIR/metrics.json as 'run' does, "
        "plus per-agent deadline misses, latencies and CPU time (docs/protocol.md).",
    )
    parser.add_argument("scenario", help="scenario YAML file or builtin scenario name")
    parser.add_argument("--out", required=True, help="output directory")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", help="wait for every agent (default)")
    mode.add_argument("--realtime", action="store_true", help="the world keeps the clock")
    parser.add_argument("--speed", type=float, help="real-time factor with --realtime (default 1)")
    parser.add_argument(
        "--on-miss", choices=["schedule", "hold"], default="schedule",
        help="a vehicle whose agent misses a period gets the next force of its last "
        "schedule (default) or its previous force held (docs/protocol.md)",
    )  # fmt: skip
    _add_run_options(parser)
    parser.add_argument("--fleet", default="auvdmpc", help="fleet name (key prefix)")
    parser.add_argument(
        "--listen", help="the world's endpoint tcp/HOST:PORT (default: a free loopback port)"
    )
    parser.add_argument(
        "--kill", type=_vehicle_at, action="append", default=[], metavar="AUV@T",
        help="SIGKILL that AUV's agent at time T (repeatable)",
    )  # fmt: skip
    parser.add_argument(
        "--restart", type=_vehicle_at, action="append", default=[], metavar="AUV@T",
        help="start that AUV's agent again at time T (repeatable)",
    )  # fmt: skip
    parser.add_argument(
        "--startup-timeout", type=float, default=300.0, help="longest wait for the agents [s]"
    )
    parser.add_argument("--quiet", action="store_true", help="no summary")
    parser.set_defaults(handler=_fleet)


def _export_bag(args: argparse.Namespace) -> int:
    _need_fleet_extra("export-bag")
    from auvdmpc.fleet.bag import export_bag

    if not (Path(args.result_dir) / "result.nc").is_file():
        raise _UsageError(
            f"RESULT_DIR: expected a run directory with result.nc, got {args.result_dir!r}"
        )
    try:
        summary = export_bag(args.result_dir, args.out)
    except ValueError as exc:
        raise _UsageError(str(exc)) from None
    if not args.quiet:
        print(f"{summary.path}: {summary.messages} messages on {len(summary.topics)} topics")
        if not any(topic.endswith("/plan") for topic in summary.topics):
            print("no /auv<i>/plan topics: the run did not log its plans (output.plans: true)")
    return EXIT_OK


def _register_export_bag(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    parser = subparsers.add_parser(
        "export-bag",
        help="a run as a ROS 2 bag (MCAP) for Foxglove or rviz (the fleet extra)",
        description="Write RESULT_DIR/result.nc as a ROS 2 bag in MCAP storage: /clock, "
        "/auvI/odom, /auvI/wrench, /auvI/target (docs/protocol.md).",
    )
    parser.add_argument("result_dir", help="run directory (with result.nc)")
    parser.add_argument("out", help="output file OUT.mcap")
    parser.add_argument("--quiet", action="store_true", help="no summary")
    parser.set_defaults(handler=_export_bag)


# -- report --------------------------------------------------------------------------------
def _register_report(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    """``auvdmpc report RESULT_DIR [RESULT_DIR ...] [--out DIR]``: figures and report.html.

    Exit status 2 with one line when a folder is missing or is not a result folder.
    """

    def report(args: argparse.Namespace) -> int:
        from auvdmpc.run_report import NotAResultError, report_results

        if args.out is None and len(args.folders) > 1:
            raise _UsageError("--out: expected a report folder for several result folders")
        try:
            html = report_results(args.folders, args.out)
        except NotAResultError as exc:
            raise _UsageError(str(exc)) from None
        if not args.quiet:
            print(f"report: {html}")
        return EXIT_OK

    parser = subparsers.add_parser(
        "report",
        help="figures and a self-contained report.html of result folders",
        description="Draw the figures that fit any run (3-D paths with the reference, "
        "formation errors, pair distances against r_s, forces against their bounds, observer "
        "errors, solve times) for one or more result folders side by side, and write "
        "DIR/figures/, DIR/report.md and DIR/report.html.",
    )
    parser.add_argument("folders", nargs="+", metavar="RESULT_DIR", help="result folder(s)")
    parser.add_argument(
        "--out", help="report folder (default: the result folder, when there is one)"
    )
    parser.add_argument("--quiet", action="store_true", help="print nothing")
    parser.set_defaults(handler=report)


#: Every subcommand, in the order ``--help`` lists them.
SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction[_Parser]], None], ...] = (
    _register_reproduce,
    _register_run,
    _register_report,
    _register_check_collisions,
    _register_validate,
    _register_scenario,
    _register_sweep,
    _register_bench,
    _register_agent,
    _register_fleet,
    _register_export_bag,
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand of :data:`SUBCOMMANDS`."""
    parser = _Parser(
        prog="auvdmpc",
        description="Distributed dual closed-loop MPC formation control of AUV fleets.",
    )
    parser.add_argument("--version", action="version", version=f"auvdmpc {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for register in SUBCOMMANDS:
        register(subparsers)
    return parser


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _describe_os_error(exc: OSError) -> str:
    reason = exc.strerror or str(exc)
    return f"cannot read {exc.filename!r}: {reason}" if exc.filename else reason


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (never raises, never exits).

    Parameters
    ----------
    argv
        Arguments without the program name; ``None`` reads ``sys.argv[1:]``.
    """
    try:
        args = build_parser().parse_args(argv)
        handler: Handler = args.handler
        return handler(args)
    except _ParserExit as exc:
        return exc.status
    except _UsageError as exc:
        message, status = str(exc), EXIT_INPUT
    except ScenarioError as exc:
        message, status = str(exc), EXIT_INPUT
    except SolverUnavailable as exc:
        message, status = str(exc), EXIT_INPUT
    except OSError as exc:
        message, status = _describe_os_error(exc), EXIT_INPUT
    except KeyboardInterrupt:
        message, status = "interrupted", EXIT_INTERRUPTED
    except Exception as exc:  # last resort: one line, no traceback
        message = f"internal error ({type(exc).__name__}): {exc}; please report it"
        status = EXIT_INTERNAL
    sys.stderr.write(f"error: {_one_line(message)}\n")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
