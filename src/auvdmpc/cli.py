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
    Scenario,
    ScenarioError,
    builtin_scenario,
    builtin_scenario_names,
    builtin_scenario_text,
    load_scenario,
)
from auvdmpc.mpc.qp import SolverUnavailable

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
        )
    if not run.complete:
        sys.stderr.write(f"error: run incomplete: {m['reason']} (results written to {out})\n")
        # Ctrl-C: the partial results are written (marked incomplete) and the status says so
        return EXIT_INTERRUPTED if run.stop_reason.interrupted else EXIT_INCOMPLETE
    return EXIT_OK


def _register_run(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run one closed-loop simulation",
        description="Run a scenario (file, or builtin name such as 'paper') and write "
        "DIR/result.nc and DIR/metrics.json.",
    )
    parser.add_argument("scenario", help="scenario YAML file or builtin scenario name")
    parser.add_argument("--scheme", choices=("a", "b", "c"), help="override the scheme")
    parser.add_argument("--seed", type=_non_negative_int, help="override the seed")
    parser.add_argument("--duration", type=float, help="override the duration [s]")
    parser.add_argument("--collision", choices=("on", "off"), help="collision avoidance")
    parser.add_argument("--out", help="output directory (default results/<name>-<scheme>)")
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
    parser.add_argument("--schemes", nargs="+", choices=("a", "b", "c"), default=["a", "b"])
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
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=bench)


#: Every subcommand, in the order ``--help`` lists them.
SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction[_Parser]], None], ...] = (
    _register_reproduce,
    _register_run,
    _register_check_collisions,
    _register_validate,
    _register_scenario,
    _register_sweep,
    _register_bench,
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
