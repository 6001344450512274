"""Where the time of one closed-loop run goes, function by function (wall and CPU time).

Wraps the controllers, observers, plant, agents and the plan exchange with timers (each
wrapper adds well under a microsecond per call), runs the paper scenario once to load
the caches and once timed, and prints the time per call and in total. This is how the
optimisations of BENCHMARKS.md were chosen; py-spy (``py-spy record --native``) gives
the same picture inside the compiled kernels.

Run: ``python benchmarks/profile_closed_loop.py [--scheme a] [--duration 600] [--repeats 5]``.

With ``--repeats R`` the same deterministic run is made R times and the last column is the
mean over the calls of each call's fastest time over the R runs: what a shared machine's
load disturbs least (a spike slows a few calls of one run, not the same call in every
run), the figure to compare two source trees by. With ``--only Agent.step OuterLoop.solve
...`` only those are timed (names as printed): each wrapper's own cost then stays out of
the others' figures.
"""

from __future__ import annotations

import argparse
import importlib
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import auvdmpc.agent as agent_module
import auvdmpc.mpc.inner_loop as inner_module
import auvdmpc.mpc.outer_loop as outer_module
import auvdmpc.network as network_module
import auvdmpc.observers.base as observer_module
import auvdmpc.sim.plant as plant_module
from auvdmpc.config import builtin_scenario, with_overrides
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import run_closed_loop

#: key -> [wall s, cpu s, calls, wall s of every call]
Totals = dict[str, list[Any]]


def _terms_module() -> Any:
    """auvdmpc.mpc.terms (the cost terms), or outer_loop in a tree from before it."""
    try:
        return importlib.import_module("auvdmpc.mpc.terms")
    except ImportError:
        return outer_module


def _optional_module(name: str) -> Any:
    try:
        return importlib.import_module(name)
    except ImportError:  # an older source tree without it
        return None


blocks_module = _optional_module("auvdmpc.mpc.blocks")
bank_module = _optional_module("auvdmpc.observers.bank")


def _timed(function: Callable[..., Any], key: str, totals: Totals) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        wall, cpu = time.perf_counter(), time.thread_time()
        try:
            return function(*args, **kwargs)
        finally:
            entry = totals.setdefault(key, [0.0, 0.0, 0.0, []])
            took = time.perf_counter() - wall
            entry[0] += took
            entry[1] += time.thread_time() - cpu
            entry[2] += 1
            entry[3].append(took)

    return wrapper


def instrument(totals: Totals, only: set[str] | None = None) -> set[str]:
    """Replace the functions and methods worth timing by timed wrappers (those named in
    ``only`` when given); returns the names of all that this tree has.

    Names a source tree does not have are skipped, so the script also profiles older
    revisions (``PYTHONPATH=<exported src> python benchmarks/profile_closed_loop.py``).
    """
    kernels = (
        (outer_module, "_outer_prediction"),
        (outer_module, "plans_from_decision"),
        (inner_module, "_inner_prediction"),
        (inner_module, "plans_from_decision"),
        (blocks_module, "solve_unconstrained"),
        (outer_module, "accumulate_target"),
        (outer_module, "combine_terms"),
        (_terms_module(), "combine_terms"),
    )
    known: set[str] = set()
    for module, name in kernels:
        key = f"{name} (kernel)"
        if not hasattr(module, name):
            continue
        known.add(key)
        if only is None or key in only:
            setattr(module, name, _timed(getattr(module, name), key, totals))
    methods = (
        (agent_module.Agent, "step"),
        (agent_module.Agent, "observe"),
        (outer_module.OuterLoop, "solve"),
        (inner_module.InnerLoop, "solve"),
        (getattr(blocks_module, "BlockSolver", None), "solve"),
        (network_module.PlanExchange, "proximity_candidates"),
        (network_module.PlanExchange, "post"),
        (plant_module.Plant, "advance"),
        (observer_module.DisturbanceObserver, "run"),
        (getattr(bank_module, "ObserverBank", None), "run"),
    )
    for cls, name in methods:
        if cls is None or not hasattr(cls, name):
            continue
        key = f"{cls.__name__}.{name}"
        known.add(key)
        if only is None or key in only:
            setattr(cls, name, _timed(getattr(cls, name), key, totals))
    return known


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scheme", choices=("a", "b", "c"), default="a")
    parser.add_argument("--duration", type=float, default=600.0)
    parser.add_argument(
        "--collision-form",
        choices=("robust", "midpoint", "paper"),
        help="outer.collision.form (default: the scenario's; leave out for a tree without it)",
    )
    parser.add_argument("--repeats", type=int, default=1, help="identical runs (>= 1)")
    parser.add_argument(
        "--only", nargs="+", metavar="NAME", help="time only these (e.g. Agent.step)"
    )
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats: expected >= 1, got {args.repeats}")
    form = {} if args.collision_form is None else {"outer.collision.form": args.collision_form}
    totals: Totals = {}
    known = instrument(totals, None if args.only is None else set(args.only))
    if unknown := set(args.only or ()) - known:
        parser.error(f"--only: expected names among {sorted(known)}, got {sorted(unknown)}")
    paper = builtin_scenario("paper")
    warm = {"scheme": args.scheme, "duration": 5.0} | form
    run_closed_loop(build_setup(with_overrides(paper, warm)))
    scenario = with_overrides(paper, {"scheme": args.scheme, "duration": args.duration} | form)
    fastest: dict[str, Any] = {}
    for _ in range(args.repeats):
        totals.clear()
        logs = run_closed_loop(build_setup(scenario))
        for key, entry in totals.items():
            took = np.array(entry[3])
            fastest[key] = np.minimum(fastest[key], took) if key in fastest else took
    print(
        f"scheme ({args.scheme}), {args.duration:g} s: wall {logs.wall_time:.3f} s, "
        f"controllers {logs.controller_time:.3f} s, plant {logs.plant_time:.3f} s, "
        f"observers {logs.observer_time:.3f} s, logging {logs.logging_time:.3f} s"
    )
    print(
        f"{'function':44s} {'calls':>7} {'us/call':>8} {'cpu us':>7} {'total s':>8} {'min us':>7}"
    )
    for key, (wall, cpu, calls, _) in sorted(totals.items(), key=lambda item: -item[1][0]):
        print(
            f"{key:44s} {calls:7.0f} {wall / calls * 1e6:8.1f} {cpu / calls * 1e6:7.1f} "
            f"{wall:8.3f} {fastest[key].mean() * 1e6:7.2f}"
        )


if __name__ == "__main__":
    main()
