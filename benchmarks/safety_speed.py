"""CPU time of the closed loop per collision form (BENCHMARKS.md "Safety layer").

What the schemes section of ``auvdmpc bench`` times (the closed loop alone, the setup built
outside, CPU time of its thread) for ``outer.collision.form: midpoint`` and the default
(robust) on the paper scenario, and the navigation example (examples/navigation/usbl_dvl.yaml)
the same way; the cases interleaved in every repeat, so that a change of load hits each:

    python benchmarks/safety_speed.py --repeats 5 [--schemes ab] [--json FILE]

It uses only what the bench itself exposes, so an older tree is measured with the same
script: ``PYTHONPATH=<that tree>/src python benchmarks/safety_speed.py`` (alternate the
two, the machine's load moves every absolute number).

``--items``: what each part of the robust form costs per vehicle and period, scheme (a),
by taking it out: the controllers' CPU time per period (``sense`` and every agent's step,
the search for candidates included), median over the second half of a 300 s run (no row
after the first seconds), minimum over the repeats, with each item replaced by a no-op
(the results then change; only the time is read).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import auvdmpc
import auvdmpc.agent as agent_module
import auvdmpc.mpc.outer_loop as outer_module
import auvdmpc.network as network_module
import auvdmpc.sim.closed_loop as loop_module
from auvdmpc.config import with_overrides
from auvdmpc.experiments.bench import paper_scenario
from auvdmpc.experiments.bench_instruments import closed_loop_run
from auvdmpc.sim.build import build_setup

NAVIGATION = Path(__file__).resolve().parent.parent / "examples" / "navigation" / "usbl_dvl.yaml"
FORMS = ("midpoint", "robust")
WARM_S = 5.0


def _cases(schemes: str, duration: float) -> dict[str, auvdmpc.Scenario]:
    cases = {
        f"({scheme}) {form}": paper_scenario(scheme, duration, form)
        for scheme in schemes
        for form in FORMS
    }
    nav = auvdmpc.load_scenario(NAVIGATION)
    cases["(a) navigation usbl_dvl, robust"] = with_overrides(
        nav, {"scheme": "a", "duration": duration}
    )
    return cases


#: (module or class, attribute, no-op) per item of ``--items``.
Patch = tuple[object, str, Callable[..., Any]]


def _no_candidates(self: Any, radius: float, k: int | None = None) -> list[Any]:
    return [np.empty(0, dtype=np.intp)] * self.n_auv


ITEMS: dict[str, list[Patch]] = {
    "robust (the default)": [],
    "candidates (search, messages, left-out test)": [
        (network_module.PlanExchange, "proximity_candidates", _no_candidates)
    ],
    "commitment check of the relaxed plan": [
        (outer_module.OuterLoop, "_keeps_commitment", lambda self, eta, y: True)
    ],
    "tube error": [(agent_module.Agent, "_tube_error", lambda self, k, eta: math.nan)],
    "backup check": [
        (outer_module.OuterLoop, "_backup", lambda self, r, e, v, vp, yp, o, ra: (0, vp, yp))
    ],
    "safety logs": [(loop_module, "_record_safety", lambda *args: None)],
}


def _period_cpu(scenario: auvdmpc.Scenario, patches: list[Patch]) -> float:
    """Median CPU time [us] per vehicle of the controllers' part of a period (_Run.plan)
    over the second half of the run, with ``patches`` applied."""
    saved = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]
    plan = loop_module._Run.plan
    times: list[float] = []

    def timed(self: Any, k: int, kb: int) -> Any:
        start = time.thread_time_ns()
        out = plan(self, k, kb)
        times.append(time.thread_time_ns() - start)
        return out

    try:
        for owner, name, value in patches:
            setattr(owner, name, value)
        loop_module._Run.plan = timed  # type: ignore[method-assign]
        loop_module.run_closed_loop(build_setup(scenario))
    finally:
        loop_module._Run.plan = plan  # type: ignore[method-assign]
        for owner, name, value in saved:
            setattr(owner, name, value)
    return float(np.median(times[len(times) // 2 :])) / scenario.n_auv / 1e3


def items(repeats: int) -> int:
    """The ``--items`` table (module docstring)."""
    paper = paper_scenario("a", 300.0, "robust")
    cases: dict[str, tuple[auvdmpc.Scenario, list[Patch]]] = {
        "midpoint": (paper_scenario("a", 300.0, "midpoint"), [])
    }
    cases |= {name: (paper, patches) for name, patches in ITEMS.items()}
    for scenario, patches in cases.values():
        _period_cpu(with_overrides(scenario, {"duration": WARM_S}), patches)
    best = {name: math.inf for name in cases}
    for _ in range(repeats):
        for name, (scenario, patches) in cases.items():
            best[name] = min(best[name], _period_cpu(scenario, patches))
    base = best["robust (the default)"]
    print(f"{auvdmpc.__file__}: load average at the end {os.getloadavg()}")
    print("| scheme (a), per vehicle and period | CPU us | item costs (robust - this) |")
    print("|---|---|---|")
    for name, value in best.items():
        print(f"| {name} | {value:.1f} | {base - value:+.1f} |")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--schemes", default="ab")
    parser.add_argument("--duration", type=float, default=600.0)
    parser.add_argument("--json", type=Path, help="also write every run here")
    parser.add_argument("--items", action="store_true", help="the cost of each item instead")
    args = parser.parse_args(argv)
    if args.items:
        return items(args.repeats)
    cases = _cases(args.schemes, args.duration)
    for scenario in cases.values():  # load the numba cache, warm every code path
        closed_loop_run(with_overrides(scenario, {"duration": WARM_S}))
    cpu: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, scenario in cases.items():
            row: dict[str, Any] = closed_loop_run(scenario)
            cpu[name].append(float(row["cpu_s"]))
    print(f"{auvdmpc.__file__}: load average at the end {os.getloadavg()}")
    print("| case | CPU s min | CPU s median | x real time (min) |")
    print("|---|---|---|---|")
    for name, values in cpu.items():
        best = min(values)
        print(
            f"| {name} | {best:.3f} | {statistics.median(values):.3f} | "
            f"{args.duration / best:.0f} |"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(cpu, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
