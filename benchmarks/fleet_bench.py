"""Real-time fleet runs (docs/protocol.md, BENCHMARKS.md "Fleet over Zenoh").

Runs ``auvdmpc fleet --realtime`` configurations (the world in this process, one agent
process per vehicle) and prints per configuration: deadline misses per 1000 periods
(all agents together), message latency p50/p99 world -> agent and agent -> world, CPU
time per agent per simulated second, and the machine's load. Never asserts a time.

    python benchmarks/fleet_bench.py                 # 4 AUVs 1x 60 s, 20x 120 s; 16 AUVs 1x 30 s
    python benchmarks/fleet_bench.py --only 4x1 --duration 20
    python benchmarks/fleet_bench.py --only acoustic4x20   # the acoustic link, codec frames
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from auvdmpc import builtin_scenario, load_scenario
from auvdmpc.experiments.bench import grid_scenario
from auvdmpc.experiments.runner import apply_run_options
from auvdmpc.fleet.run import run_fleet
from auvdmpc.fleet.world import FleetOptions, Mode

#: name -> (AUVs, speed, default simulated duration [s], example scenario or None)
CONFIGS = {
    "4x1": (4, 1.0, 60.0, None),
    "4x20": (4, 20.0, 120.0, None),
    "16x1": (16, 1.0, 30.0, None),
    "acoustic4x20": (4, 20.0, 120.0, "comm/acoustic_500bps.yaml"),
}
DEFAULT = ("4x1", "4x20", "16x1")
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def measure(
    n_auv: int, speed: float, duration: float, example: str | None = None
) -> dict[str, object]:
    if example is not None:
        scenario = apply_run_options(load_scenario(EXAMPLES / example), duration=duration)
    elif n_auv == 4:
        scenario = apply_run_options(builtin_scenario("paper"), duration=duration)
    else:
        scenario = grid_scenario(n_auv, duration)
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        run = run_fleet(
            scenario,
            options=FleetOptions(mode=Mode.REALTIME, speed=speed, startup_timeout=1800),
            log_dir=Path(tmp),
        )
    agents = run.metrics["fleet"]["agents"]
    misses = sum(a["deadline_misses"] for a in agents)
    periods = sum(a["deadline_misses"] + a["periods_answered"] for a in agents)

    def pooled(key: str) -> float:
        return float(np.median([a[key] for a in agents if a[key] is not None]))

    return {
        "auvs": n_auv,
        "speed": speed,
        "simulated_s": duration,
        "complete": run.complete,
        "misses_per_1000": 1000.0 * misses / periods,
        "latency_in_p50_ms": 1e3 * pooled("latency_in_p50_s"),
        "latency_in_p99_ms": 1e3 * pooled("latency_in_p99_s"),
        "latency_out_p50_ms": 1e3 * pooled("latency_out_p50_s"),
        "latency_out_p99_ms": 1e3 * pooled("latency_out_p99_s"),
        "cpu_per_agent_s": pooled("cpu_time_s"),
        "cpu_share_per_agent": pooled("cpu_time_s") * speed / duration,
        "min_pair_distance_m": run.metrics["min_pair_distance_m"],
        "load_before": load,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=sorted(CONFIGS), action="append")
    parser.add_argument("--duration", type=float, help="override every simulated duration")
    parser.add_argument("--out", help="also write the results as JSON")
    args = parser.parse_args()
    results = []
    for name in args.only or DEFAULT:
        n, speed, duration, example = CONFIGS[name]
        res = measure(n, speed, args.duration or duration, example)
        results.append(res)
        print(json.dumps({"config": name, **res}), flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
