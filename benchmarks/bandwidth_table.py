"""The bandwidth table behind the figure of docs/communication.md (benchmarks/comm_runs.py).

Every (channel, threshold, seed) of the paper scenario, one CSV row per run with the
columns :mod:`auvdmpc.comm_figure` reads:

    python benchmarks/bandwidth_table.py bandwidth.csv --seeds 0 1 2
    python -m auvdmpc.comm_figure bandwidth.csv bandwidth.png --group comm.trigger.threshold
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from comm_runs import run_once

from auvdmpc.comm.channel import AcousticSettings, ChannelKind
from auvdmpc.comm.exchange import CommSettings
from auvdmpc.comm.trigger import TriggerSettings
from auvdmpc.config import builtin_scenario

RATES = (0.0, 5000.0, 1000.0, 500.0, 200.0, 80.0)  # 0: the ideal channel
THRESHOLDS = (0.0, 0.3, 1.0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", type=Path)
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--duration", type=float, default=600.0)
    args = p.parse_args(argv)
    base = builtin_scenario("paper")
    scenario = type(base).model_validate({**base.model_dump(), "duration": args.duration})
    with args.out.open("w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(
            ["channel", "comm.trigger.threshold", "seed", "bit_rate_per_vehicle_bps",
             "rms_formation_error_m", "min_pair_distance_m", "settling_time_s",
             "messages_sent"]
        )  # fmt: skip
        for rate in RATES:
            for thr in THRESHOLDS:
                comm = CommSettings(
                    kind=ChannelKind.IDEAL if rate == 0 else ChannelKind.ACOUSTIC,
                    acoustic=AcousticSettings(bit_rate=rate or 500.0),
                    trigger=TriggerSettings(threshold=thr, max_silence=10),
                )
                for seed in args.seeds:
                    r = run_once(scenario, comm, seed)
                    out.writerow(
                        ["ideal" if rate == 0 else f"{rate:g}", thr, seed,
                         r["bps_per_vehicle"], r["rms_m"], r["min_dist_m"], r["settling_s"],
                         r["messages_sent"]]
                    )  # fmt: skip
                    fh.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
