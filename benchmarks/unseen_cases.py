"""Fresh draws outside the acceptance sweeps (docs/safety.md "Beyond the acceptance cases").

Fleets, formations and links the acceptance sweeps do not hold: the 16- and 64-vehicle
grids of examples/grid16_lemniscate.yaml with half the messages lost in bursts of 10
(schemes a and b, and with plans 8 periods late), its 16 vehicles under scheme (c), a
circle of 8, a line of 6 and a wedge of 5 in the same start box with delays and losses,
and the paper scenario with plans 4 periods late and 30 % lost in bursts of 5. Seeds come
from one seeded generator (one stream per case), 60 s each. Prints the closest pair of
every run (from the logged positions) and the breaches of A1 and A4, then one line per
case.

    python benchmarks/unseen_cases.py [--draws 10] [--cases grid16-bursts paper-late ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from auvdmpc.config import Scenario, builtin_scenario, load_scenario, with_overrides
from auvdmpc.experiments.runner import simulate

GRID = Path(__file__).resolve().parents[1] / "examples" / "grid16_lemniscate.yaml"
SEED = 20261218
BURSTS = {"faults.comm.loss_probability": 0.5, "faults.comm.burst_length": 10}


class Case(NamedTuple):
    """One unseen case: its base scenario, the fields it changes and the scheme."""

    name: str
    base: str
    fields: dict[str, Any]
    scheme: str


CASES = (
    Case("grid16-bursts", "grid", BURSTS, "a"),
    Case("grid16-bursts-b", "grid", BURSTS, "b"),
    Case("grid16-bursts-late", "grid", {**BURSTS, "faults.comm.delay_periods": 8}, "a"),
    Case("grid16-c", "grid", {}, "c"),
    Case("grid64-bursts", "grid", {**BURSTS, "formation.n_auv": 64}, "a"),
    Case(
        "circle8-bursts-late",
        "grid",
        {
            **BURSTS,
            "faults.comm.delay_periods": 4,
            "formation.kind": "circle",
            "formation.n_auv": 8,
            "formation.spacing": 12.0,
        },
        "b",
    ),
    Case(
        "line6-late",
        "grid",
        {
            "faults.comm.delay_periods": 8,
            "formation.kind": "line",
            "formation.n_auv": 6,
            "formation.spacing": 6.0,
        },
        "a",
    ),
    Case(
        "wedge5-lossy",
        "grid",
        {
            "faults.comm.loss_probability": 0.3,
            "faults.comm.burst_length": 5,
            "formation.kind": "wedge",
            "formation.n_auv": 5,
            "formation.spacing": 7.0,
        },
        "b",
    ),
    Case(
        "paper-late",
        "paper",
        {
            "faults.comm.loss_probability": 0.3,
            "faults.comm.burst_length": 5,
            "faults.comm.delay_periods": 4,
        },
        "b",
    ),
)


def _base(name: str) -> Scenario:
    return load_scenario(GRID) if name == "grid" else builtin_scenario(name)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=10, help="runs per case")
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument(
        "--cases", nargs="+", choices=[c.name for c in CASES], default=[c.name for c in CASES]
    )
    args = parser.parse_args()
    streams = np.random.default_rng(SEED).spawn(len(CASES))
    print("| case (scheme) | seed | closest pair [m] | tube exceedances | commitment breaks |")
    print("|---|---|---|---|---|")
    totals = []
    for case, rng in zip(CASES, streams, strict=True):
        if case.name not in args.cases:
            continue
        base = _base(case.base)
        closest = []
        for seed in rng.integers(0, 2**53, args.draws):
            fields = {**case.fields, "seed": int(seed), "duration": args.duration}
            fields["outer.collision.form"] = "robust"
            m = simulate(with_overrides(base, fields), scheme=case.scheme).metrics
            closest.append(m["min_pair_distance_m"])
            print(
                f"| {case.name} ({case.scheme}) | {int(seed)} | {m['min_pair_distance_m']:.2f} | "
                f"{m['tube_exceedances']} | {m['commitment_breaks']} |",
                flush=True,
            )
        if closest:
            below = sum(d < base.outer.collision.r_s for d in closest)
            totals.append(f"{case.name}: {below} of {len(closest)} below r_s, "
                          f"closest {min(closest):.2f} m")  # fmt: skip
    print("\n" + "\n".join(totals))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
