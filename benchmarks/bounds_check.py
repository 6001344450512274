"""Every compiled kernel's array accesses checked: short runs of the hardest cases with
numba's bounds checking on (docs/decisions.md "Compiled kernels: bounds").

numba does not check indices: a kernel that reads or writes past an array corrupts memory
silently or crashes the process. This script runs, in a fresh process with
``NUMBA_BOUNDSCHECK=1`` and an empty numba cache (so that every kernel is compiled with the
checks; a few minutes), the paper scenario under every scheme, plans 4 s old and losses in
bursts (robust rows, commitment rows), navigation, the acoustic links, the event trigger,
a 16-vehicle grid and a stopped vehicle; an index out of bounds is an IndexError with the
kernel in the traceback instead of undefined behaviour.

    python benchmarks/bounds_check.py [--duration 60]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent

#: (name, builtin scenario name or example file, overrides)
CASES: list[tuple[str, str, dict[str, Any]]] = [
    ("paper (a)", "paper", {}),
    ("paper (b)", "paper", {"scheme": "b"}),
    ("paper (c)", "paper", {"scheme": "c"}),
    # the draw whose commitment rows traded places with collision rows (decisions)
    ("plans 4 s old", "paper", {"faults.comm.delay_periods": 8, "seed": 7481097621653889}),
    ("losses in bursts", "paper", {"faults.comm.loss_probability": 0.5,
                                   "faults.comm.burst_length": 10}),
    ("navigation", "examples/navigation/usbl_dvl.yaml", {}),
    ("500 bit/s", "examples/comm/acoustic_500bps.yaml", {}),
    ("80 bit/s", "examples/comm/acoustic_80bps.yaml", {}),
    ("event-triggered", "examples/comm/event_triggered.yaml", {}),
    ("16-vehicle grid", "examples/grid16_lemniscate.yaml", {}),
    ("vehicle stop", "examples/faults/vehicle_stop.yaml", {}),
]  # fmt: skip


def run_cases(duration: float) -> int:
    """Run every case in this process; the number that failed."""
    from auvdmpc.config import builtin_scenario, load_scenario, with_overrides
    from auvdmpc.experiments.runner import simulate

    failed = 0
    for name, source, overrides in CASES:
        yaml = source.endswith(".yaml")
        base = load_scenario(ROOT / source) if yaml else builtin_scenario(source)
        start = time.perf_counter()
        try:
            run = simulate(with_overrides(base, {"duration": duration} | overrides))
        except Exception:  # report every case, then fail
            failed += 1
            print(f"{name:18s} FAILED", flush=True)
            traceback.print_exc()
            continue
        distance = run.metrics["min_pair_distance_m"]
        elapsed = time.perf_counter() - start
        print(f"{name:18s} ok  {elapsed:6.1f} s  closest pair {distance:.2f} m", flush=True)
    return failed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated s per case")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        return 1 if run_cases(args.duration) else 0
    with tempfile.TemporaryDirectory(prefix="auvdmpc-boundscheck-") as cache:
        env = dict(os.environ, NUMBA_BOUNDSCHECK="1", NUMBA_CACHE_DIR=cache)
        command = [sys.executable, __file__, "--child", "--duration", str(args.duration)]
        return subprocess.run(command, env=env, check=False).returncode


if __name__ == "__main__":
    raise SystemExit(main())
