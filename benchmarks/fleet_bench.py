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
from typing import Any

import numpy as np

from auvdmpc import builtin_scenario, load_scenario
from auvdmpc.experiments.bench import grid_scenario
from auvdmpc.experiments.runner import apply_run_options, write_run
from auvdmpc.fleet.run import run_fleet
from auvdmpc.fleet.world import FleetOptions, MissPolicy, Mode

#: name -> (AUVs, speed, default simulated duration [s], example scenario or None)
CONFIGS = {
    "4x1": (4, 1.0, 60.0, None),
    "4x20": (4, 20.0, 120.0, None),
    "16x1": (16, 1.0, 30.0, None),
    "acoustic4x20": (4, 20.0, 120.0, "comm/acoustic_500bps.yaml"),
    "4x50": (4, 50.0, 120.0, None),  # stress: 8 ms to answer, many misses
}
DEFAULT = ("4x1", "4x20", "16x1")
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def measure(
    n_auv: int,
    speed: float,
    duration: float,
    example: str | None = None,
    on_miss: MissPolicy = MissPolicy.SCHEDULE,
    keep: Path | None = None,
) -> dict[str, object]:
    if example is not None:
        scenario = apply_run_options(load_scenario(EXAMPLES / example), duration=duration)
    elif n_auv == 4:
        scenario = apply_run_options(builtin_scenario("paper"), duration=duration)
    else:
        scenario = grid_scenario(n_auv, duration)
    dump = scenario.model_dump()  # the plans logged: the A1 check below reads them
    scenario = type(scenario).model_validate({**dump, "output": {**dump["output"], "plans": True}})
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        run = run_fleet(
            scenario,
            options=FleetOptions(
                mode=Mode.REALTIME, speed=speed, startup_timeout=1800, on_miss=on_miss
            ),
            log_dir=Path(tmp),
        )
    if keep is not None:
        write_run(run, keep)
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
        "time_below_rs_s": run.metrics["time_below_safe_distance_s"],
        "scheduled_periods": sum(a["scheduled_periods"] for a in agents),
        "tube_exceedances": run.metrics.get("tube_exceedances"),
        "max_tube_error_m": run.metrics.get("max_tube_error_m"),
        "commitment_breaks": run.metrics.get("commitment_breaks"),
        **flown_error(run.dataset),
        "load_before": load,
        "load_after": os.getloadavg(),
    }


def flown_error(ds: Any) -> dict[str, float]:
    """A1 as the neighbours see it, from result.nc: at every period k, ||p(k) - y(k|s)||
    with s the last period before k whose plan the world used (the plan the others hold;
    its logged plan is NaN in a missed period); the largest over all periods, and over the
    periods right after a miss (k - s >= 2)."""
    plans = ds["plan"].values  # (period, auv, Np, 5)
    t = ds["time"].values
    n_periods, n_auv, horizon = plans.shape[:3]
    Ts = float(ds.attrs.get("controller_period", 0.5))
    rows = np.searchsorted(t, np.arange(n_periods) * Ts)
    eta = ds["eta"].values[np.minimum(rows, len(t) - 1)]
    used = np.isfinite(plans[:, :, 0, 0])
    worst, after_miss = 0.0, 0.0
    for i in range(n_auv):
        s = -1
        for k in range(n_periods):
            if s >= 0 and k - s - 1 < horizon:
                err = float(np.linalg.norm(eta[k, i, :3] - plans[s, i, k - s - 1, :3]))
                worst = max(worst, err)
                if k - s >= 2:
                    after_miss = max(after_miss, err)
            if used[k, i]:
                s = k
    return {"flown_error_max_m": worst, "flown_error_after_miss_max_m": after_miss}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=sorted(CONFIGS), action="append")
    parser.add_argument("--duration", type=float, help="override every simulated duration")
    parser.add_argument("--out", help="also write the results as JSON")
    parser.add_argument(
        "--on-miss",
        choices=[m.value for m in MissPolicy],
        default=MissPolicy.SCHEDULE.value,
        help="force of a vehicle whose agent missed a period (docs/protocol.md)",
    )
    parser.add_argument("--keep", help="also write each run's result.nc there (DIR/<config>)")
    args = parser.parse_args()
    results = []
    for name in args.only or DEFAULT:
        n, speed, duration, example = CONFIGS[name]
        keep = None if args.keep is None else Path(args.keep) / name
        res = measure(n, speed, args.duration or duration, example, MissPolicy(args.on_miss), keep)
        results.append(res)
        print(json.dumps({"config": name, **res}), flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
