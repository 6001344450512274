"""Fresh draws outside the acceptance sweeps (docs/safety.md "Beyond the acceptance cases").

The 16-vehicle grid of examples/grid16_lemniscate.yaml, scheme (a), with 50 % of the
messages lost in bursts of 10, and the paper scenario, scheme (b), with plans 4 periods
late and 30 % lost in bursts of 5; seeds from one seeded generator, 60 s each. Prints the
closest pair of every run (from the logged positions) and the breaches of A1 and A4.

    python benchmarks/unseen_cases.py [--grid-draws 6] [--paper-draws 10] [--duration 60]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from auvdmpc.config import builtin_scenario, load_scenario, with_overrides
from auvdmpc.experiments.runner import simulate

GRID = Path(__file__).resolve().parents[1] / "examples" / "grid16_lemniscate.yaml"
SEED = 20261218


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid-draws", type=int, default=6)
    parser.add_argument("--paper-draws", type=int, default=10)
    parser.add_argument("--duration", type=float, default=60.0)
    args = parser.parse_args()
    rng = np.random.default_rng(SEED)
    grid_faults = {"faults.comm.loss_probability": 0.5, "faults.comm.burst_length": 10}
    paper_faults = {
        "faults.comm.loss_probability": 0.3,
        "faults.comm.burst_length": 5,
        "faults.comm.delay_periods": 4,
    }
    cases = [
        ("grid16, 50 % lost in bursts of 10", load_scenario(GRID), grid_faults, "a", n)
        for n in rng.integers(0, 2**53, args.grid_draws)
    ] + [
        ("paper, 4 periods late, 30 % lost in bursts of 5", builtin_scenario("paper"),
         paper_faults, "b", n)
        for n in rng.integers(0, 2**53, args.paper_draws)
    ]  # fmt: skip
    print("| case | seed | closest pair [m] | tube exceedances | commitment breaks |")
    print("|---|---|---|---|---|")
    for name, base, faults, scheme, seed in cases:
        fields = {"seed": int(seed), "duration": args.duration, **faults}
        fields["outer.collision.form"] = "robust"
        m = simulate(with_overrides(base, fields), scheme=scheme).metrics
        print(
            f"| {name} ({scheme}) | {int(seed)} | {m['min_pair_distance_m']:.2f} | "
            f"{m['tube_exceedances']} | {m['commitment_breaks']} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
