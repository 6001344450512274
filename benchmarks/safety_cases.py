"""The safety acceptance cases in one process, judged from each run's Dataset (docs/safety.md).

A small stand-in for the shipped sweeps (examples/sweeps/safety_*.yaml) when a machine
has no time for them: every case runs ``--seeds`` fresh random starts (scenario seeds
1, 2, ...) and reports, per case and scheme, the smallest pair distance read from the
logged positions (``eta``), how many runs went below r_s, the settling time (< 0.5 m),
the RMS formation error over the last half, the safety layer's counts and the largest
bound violation.

    python benchmarks/safety_cases.py --seeds 3 --json out.json
    python benchmarks/safety_cases.py --seeds 3 --set outer.collision.form=\\"midpoint\\"
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from auvdmpc.config import builtin_scenario, load_scenario, with_overrides
from auvdmpc.experiments.runner import simulate

CASES: dict[str, tuple[str | None, dict[str, Any], tuple[str, ...]]] = {
    "delay 2": (None, {"faults.comm.delay_periods": 2}, ("a", "b")),
    "delay 4": (None, {"faults.comm.delay_periods": 4}, ("a", "b")),
    "delay 8": (None, {"faults.comm.delay_periods": 8}, ("a", "b")),
    "delay 16": (None, {"faults.comm.delay_periods": 16}, ("a", "b")),
    "loss 50 %": (None, {"faults.comm.loss_probability": 0.5}, ("a", "b")),
    "loss 50 %, bursts of 10": (
        None,
        {"faults.comm.loss_probability": 0.5, "faults.comm.burst_length": 10},
        ("a", "b"),
    ),
    "vehicle stop": ("examples/faults/vehicle_stop.yaml", {}, ("a", "b")),
    "thruster untold": ("examples/faults/thruster_untold.yaml", {}, ("a", "b")),
    "disturbance x2": (None, {"disturbance.paper_gain": 2.0}, ("a", "b")),
    "plant 60 %": (None, {"uncertainty.scale": 0.6}, ("a", "b")),
}


def _row(run: Any) -> dict[str, Any]:
    ds = run.dataset
    m = run.metrics
    pos = ds["eta"].values[..., :3]
    i, j = np.triu_indices(pos.shape[1], k=1)
    d = float(np.linalg.norm(pos[:, i] - pos[:, j], axis=-1).min())
    return {
        "min_distance": d,
        "settling": m["settling_time_s"],
        "rms": m["rms_formation_error_m"],
        "backup": m.get("safety_backup_periods", 0),
        "brake": m.get("safety_brake_periods", 0),
        "tube_exceed": m.get("tube_exceedances", 0),
        "max_slack": m["max_slack"],
        "fallbacks": m["qp_fallbacks"],
        "bound": max(m["max_tau_violation"], m["max_velocity_violation"]),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=120.0)
    parser.add_argument("--cases", nargs="*", default=list(CASES))
    parser.add_argument("--set", nargs="*", default=[], help="overrides path=json-value")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    extra = {p: json.loads(v) for p, _, v in (s.partition("=") for s in args.set)}
    out: dict[str, Any] = {}
    for name in args.cases:
        base_file, overrides, schemes = CASES[name]
        base = builtin_scenario("paper") if base_file is None else load_scenario(base_file)
        for scheme in schemes:
            t0 = time.perf_counter()
            rows = []
            for seed in range(1, args.seeds + 1):
                fields = {**overrides, **extra, "seed": seed, "duration": args.duration}
                rows.append(_row(simulate(with_overrides(base, fields), scheme=scheme)))
            r_s = 3.0
            settle = [r["settling"] for r in rows]
            summary = {
                "runs": len(rows),
                "below_r_s": int(sum(r["min_distance"] < r_s for r in rows)),
                "min_distance": min(r["min_distance"] for r in rows),
                "settled": int(sum(bool(np.isfinite(s)) for s in settle)),
                "settling_median": float(np.nanmedian(settle))
                if any(np.isfinite(settle))
                else None,
                "rms_median": float(np.median([r["rms"] for r in rows])),
                "backup_periods": sum(r["backup"] for r in rows),
                "brake_periods": sum(r["brake"] for r in rows),
                "tube_exceedances": sum(r["tube_exceed"] for r in rows),
                "fallbacks": sum(r["fallbacks"] for r in rows),
                "max_bound_violation": max(r["bound"] for r in rows),
            }
            out[f"{name} / {scheme}"] = summary
            took = time.perf_counter() - t0
            print(f"{name:>26} {scheme}: {json.dumps(summary, default=float)} ({took:.0f} s)")
            if args.json:
                with open(args.json, "w") as fh:
                    json.dump(out, fh, indent=1, default=float)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
