"""Fresh draws outside the acceptance sweeps (docs/safety.md "Beyond the acceptance cases").

Fleets, formations and links the acceptance sweeps do not hold: the 16- and 64-vehicle
grids of examples/grid16_lemniscate.yaml with half the messages lost in bursts of 10
(schemes a and b, and with plans 8 periods late), its 16 vehicles under scheme (c), a
circle of 8, a line of 6 and a wedge of 5 in the same start box with delays and losses,
the paper scenario with plans 4 periods late and 30 % lost in bursts of 5; and acoustic
links the shipped examples do not hold (200 and 5000 bit/s TDMA, 20 % of the packets lost,
random access, a circle of 8 at 1000 bit/s, schemes (b) and (c) over slow links, loss
rising with range, bit errors, a surface node, a line of 6), vehicles that control what
their navigation filter estimates (examples/navigation/usbl_dvl.yaml, also with late
plans and over 500 bit/s), a safety
distance of 4 m, REMUS 100 (examples/remus100.yaml) and scheme (c) under three times the
disturbance. Seeds come from one seeded generator (one stream per case), 60 s each unless
a case says otherwise (the acoustic ones 100-150 s). Prints the closest pair of every run
(from the logged positions), the breaches of A1 and A4, the final formation error and how
far the realised velocity went over (24), then one line per case.

    python benchmarks/unseen_cases.py [--draws 10] [--cases grid16-bursts paper-late ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from auvdmpc.config import Scenario, builtin_scenario, load_scenario, with_overrides
from auvdmpc.experiments.runner import simulate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: Base scenarios of the cases: a built-in name or an example file.
BASES = {
    "grid": EXAMPLES / "grid16_lemniscate.yaml",
    "nav": EXAMPLES / "navigation" / "usbl_dvl.yaml",
    "remus": EXAMPLES / "remus100.yaml",
}
SEED = 20261218
DEFAULT_DURATION_S = 60.0
BURSTS = {"faults.comm.loss_probability": 0.5, "faults.comm.burst_length": 10}
#: An acoustic TDMA link with the broadcast commitment of examples/comm/acoustic_500bps.yaml.
ACOUSTIC = {
    "outer.collision.commitment": 0.0,
    "faults.comm.stale_extrapolation": "mission",
    "comm.channel": "acoustic",
    "comm.commitment": 0.75,
    "comm.commitment_growth": 0.3,
    "comm.commitment_reserve": 0.25,
}

#: The same link for scheme (c), which keeps no broadcast box (comm.commitment 0; it ran
#: the same with the box's fields set before they were refused for it).
ACOUSTIC_C = {**ACOUSTIC, "comm.commitment": 0.0, "comm.commitment_reserve": 0.0}


class Case(NamedTuple):
    """One unseen case: its base scenario, the fields it changes, the scheme and the run's
    duration [s] (None: :data:`DEFAULT_DURATION_S`)."""

    name: str
    base: str
    fields: dict[str, Any]
    scheme: str
    duration: float | None = None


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
    Case("paper-200bps", "paper", {**ACOUSTIC, "comm.acoustic.bit_rate": 200.0}, "a", 150.0),
    Case("paper-5000bps", "paper", {**ACOUSTIC, "comm.acoustic.bit_rate": 5000.0}, "b", 100.0),
    Case(
        "paper-500bps-lossy",
        "paper",
        {**ACOUSTIC, "comm.acoustic.bit_rate": 500.0, "comm.acoustic.loss_probability": 0.2},
        "b",
        150.0,
    ),
    Case(
        "paper-1000bps-aloha",
        "paper",
        {
            **ACOUSTIC,
            "comm.acoustic.bit_rate": 1000.0,
            "comm.acoustic.mac": "aloha",
            # no slot schedule: no broadcast commitment (docs/safety.md)
            "comm.commitment": 0.0,
            "comm.commitment_reserve": 0.0,
        },
        "a",
        150.0,
    ),
    Case(
        "circle8-1000bps",
        "grid",
        {
            **ACOUSTIC,
            "comm.acoustic.bit_rate": 1000.0,
            "formation.kind": "circle",
            "formation.n_auv": 8,
            "formation.spacing": 12.0,
        },
        "a",
        150.0,
    ),
    Case("nav-usbl", "nav", {}, "a", 120.0),
    Case("nav-usbl-late", "nav", {"faults.comm.delay_periods": 4}, "b", 120.0),
    Case("paper-rs4", "paper", {"outer.collision.r_s": 4.0, "outer.collision.r_d": 8.0}, "b"),
    Case("remus", "remus", {}, "a", 120.0),
    Case("paper-disturbance3-c", "paper", {"disturbance.paper_gain": 3.0}, "c"),
    # appended, not inserted: every case keeps its stream of SEED (spawn order)
    Case("paper-500bps-c", "paper", {**ACOUSTIC_C, "comm.acoustic.bit_rate": 500.0}, "c", 150.0),
    Case("paper-80bps-b", "paper", {**ACOUSTIC, "comm.acoustic.bit_rate": 80.0}, "b", 200.0),
    Case(
        "paper-500bps-range-loss",
        "paper",
        {**ACOUSTIC, "comm.acoustic.bit_rate": 500.0, "comm.acoustic.loss_range": [5.0, 30.0]},
        "a",
        150.0,
    ),
    Case(
        "paper-500bps-bit-errors",
        "paper",
        {**ACOUSTIC, "comm.acoustic.bit_rate": 500.0, "comm.acoustic.bit_error_rate": 1e-3},
        "b",
        150.0,
    ),
    Case(
        "paper-500bps-surface",
        "paper",
        {**ACOUSTIC, "comm.acoustic.bit_rate": 500.0, "comm.acoustic.surface_node": True},
        "a",
        150.0,
    ),
    Case(
        "line6-500bps",
        "grid",
        {
            **ACOUSTIC,
            "comm.acoustic.bit_rate": 500.0,
            "formation.kind": "line",
            "formation.n_auv": 6,
            "formation.spacing": 8.0,
        },
        "a",
        150.0,
    ),
    Case("nav-usbl-500bps", "nav", {**ACOUSTIC, "comm.acoustic.bit_rate": 500.0}, "a", 150.0),
)


def _base(name: str) -> Scenario:
    return load_scenario(BASES[name]) if name in BASES else builtin_scenario(name)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=10, help="runs per case")
    parser.add_argument(
        "--duration", type=float, help="seconds per run, every case (default: the case's)"
    )
    parser.add_argument(
        "--cases", nargs="+", choices=[c.name for c in CASES], default=[c.name for c in CASES]
    )
    args = parser.parse_args()
    streams = np.random.default_rng(SEED).spawn(len(CASES))
    print(
        "| case (scheme) | seed | closest pair [m] | tube exceedances | commitment breaks "
        "| final formation error [m] | realised velocity over (24) [m/s] |"
    )
    print("|---|---|---|---|---|---|---|")
    totals = []
    for case, rng in zip(CASES, streams, strict=True):
        if case.name not in args.cases:
            continue
        base = _base(case.base)
        duration = args.duration or case.duration or DEFAULT_DURATION_S
        closest = []
        r_s = base.outer.collision.r_s
        for seed in rng.integers(0, 2**53, args.draws):
            fields = {**case.fields, "seed": int(seed), "duration": duration}
            fields["outer.collision.form"] = "robust"
            scenario = with_overrides(base, fields)
            r_s = scenario.outer.collision.r_s
            m = simulate(scenario, scheme=case.scheme).metrics
            closest.append(m["min_pair_distance_m"])
            print(
                f"| {case.name} ({case.scheme}) | {int(seed)} | {m['min_pair_distance_m']:.2f} | "
                f"{m['tube_exceedances']} | {m['commitment_breaks']} "
                f"| {m['final_formation_error_m']:.3f} "
                f"| {m['max_realised_velocity_excess']:.3f} |",
                flush=True,
            )
        if closest:
            below = sum(d < r_s for d in closest)
            totals.append(f"{case.name}: {below} of {len(closest)} below r_s, "
                          f"closest {min(closest):.2f} m")  # fmt: skip
    print("\n" + "\n".join(totals))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
