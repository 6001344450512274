"""CPU time of the closed loop per collision form (BENCHMARKS.md "Safety layer").

What the schemes section of ``auvdmpc bench`` times (the closed loop alone, the setup built
outside, CPU time of its thread) for ``outer.collision.form: midpoint`` and the default
(robust) on the paper scenario, and the navigation example (examples/navigation/usbl_dvl.yaml)
the same way; the cases interleaved in every repeat, so that a change of load hits each:

    python benchmarks/safety_speed.py --repeats 5 [--schemes ab] [--json FILE]

It uses only what the bench itself exposes, so an older tree is measured with the same
script: ``PYTHONPATH=<that tree>/src python benchmarks/safety_speed.py`` (alternate the
two, the machine's load moves every absolute number).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
from pathlib import Path
from typing import Any

import auvdmpc
from auvdmpc.config import with_overrides
from auvdmpc.experiments.bench import paper_scenario
from auvdmpc.experiments.bench_instruments import closed_loop_run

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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--schemes", default="ab")
    parser.add_argument("--duration", type=float, default=600.0)
    parser.add_argument("--json", type=Path, help="also write every run here")
    args = parser.parse_args(argv)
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
