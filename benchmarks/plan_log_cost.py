"""The cost of ``output.plans`` (the logged plans, variable ``plan``) on the paper scenario.

Five alternating runs of 600 s with and without the plans: simulate time (min, median),
the time to write result.nc and its size. Never asserts a time (BENCHMARKS.md "Logged
plans").

    python benchmarks/plan_log_cost.py
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from auvdmpc.config import builtin_scenario, with_overrides
from auvdmpc.experiments.runner import simulate, write_run


def main() -> None:
    sim: dict[bool, list[float]] = {False: [], True: []}
    write: dict[bool, list[float]] = {False: [], True: []}
    size: dict[bool, int] = {}
    for _ in range(5):
        for plans in (False, True):
            scenario = with_overrides(builtin_scenario("paper"), {"output.plans": plans})
            t0 = time.perf_counter()
            run = simulate(scenario)
            t1 = time.perf_counter()
            with tempfile.TemporaryDirectory() as tmp:
                out = write_run(run, Path(tmp) / "run")
                write[plans].append(time.perf_counter() - t1)
                size[plans] = os.path.getsize(out / "result.nc")
            sim[plans].append(t1 - t0)
    for plans in (False, True):
        s = sorted(sim[plans])
        print(
            f"plans={plans}: simulate min {s[0]:.3f} s median {s[2]:.3f} s; "
            f"write min {min(write[plans]):.3f} s; result.nc {size[plans] / 1e6:.2f} MB"
        )
    print(f"load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
