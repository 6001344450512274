"""Closed-loop runs behind a link, for the tables of docs/communication.md.

Builds the scenario's setup, replaces its exchange by a
:class:`auvdmpc.comm.exchange.CommExchange`, feeds it the true positions after every
period and collects its counters; prints one CSV row per run:

    python benchmarks/comm_runs.py --link acoustic --bit-rate 500 --seeds 0 1 2
    python benchmarks/comm_runs.py --link ideal --threshold 1.0 --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

import auvdmpc.experiments.runner as runner
from auvdmpc.comm.channel import AcousticSettings, ChannelKind
from auvdmpc.comm.exchange import CommExchange, CommSettings
from auvdmpc.comm.trigger import TriggerSettings
from auvdmpc.config import builtin_scenario, load_scenario
from auvdmpc.metrics.run import pair_distances, position_errors

_build = runner.build_setup


def run_once(scenario: Any, comm: CommSettings | None, seed: int) -> dict[str, float]:
    """One run; its metrics and link counters."""
    rows: list[Any] = []

    def build(*args: Any, **kwargs: Any) -> Any:
        setup = _build(*args, **kwargs)
        if comm is None:
            return setup
        old = setup.exchange
        ex = CommExchange(old.n_auv, old.adjacency, comm, setup.controller_period, setup.horizon)
        setup.exchange = ex
        advance = setup.plant.advance

        def advance_and_observe(*a: Any, **kw: Any) -> Any:
            out = advance(*a, **kw)
            ex.observe(a[6][-1])  # out_eta: the state at the end of the period
            return out

        post = ex.post

        def post_and_count(messages: Any) -> None:
            post(messages)
            if messages and messages[0].stamp >= 0:
                rows.append(ex.counters(len(rows)))

        setup.plant.advance = advance_and_observe
        ex.post = post_and_count  # type: ignore[method-assign]
        return setup

    runner.build_setup = build
    try:
        t0 = time.perf_counter()
        c0 = time.process_time()
        run = runner.simulate(scenario, seed=seed)
        cpu = time.process_time() - c0
        wall = time.perf_counter() - t0
    finally:
        runner.build_setup = _build
    ds = run.dataset
    m = run.metrics
    t = ds["time"].values
    err = position_errors(ds)
    dist, _ = pair_distances(ds)
    out = {
        "seed": seed,
        "wall_s": wall,
        "cpu_s": cpu,
        "complete": float(m["complete"]),
        "min_dist_m": m["min_pair_distance_m"],
        "settling_s": m["settling_time_s"],
        "rms_m": m["rms_formation_error_m"],
        "err_after_200_m": float(err[t >= 200.0].max()) if (t >= 200.0).any() else np.nan,
        "err_after_60_m": float(err[t >= 60.0].max()) if (t >= 60.0).any() else np.nan,
        "min_dist_after_0": float(dist.min()),
    }
    if rows:
        bytes_sent = np.array([r.bytes_sent for r in rows])
        sent = np.array([r.messages_sent for r in rows])
        period = float(scenario.controller_period)
        fleet_bps = 8.0 * bytes_sent.sum(axis=1) / period
        out.update(
            {
                "messages_sent": float(sent.sum()),
                "bps_per_vehicle": float(8.0 * bytes_sent.sum() / (len(rows) * period))
                / bytes_sent.shape[1],
                "fleet_bps_max_period": float(fleet_bps.max()),
                "received": float(sum(r.messages_received.sum() for r in rows)),
                "lost": float(sum(r.messages_lost.sum() for r in rows)),
                "corrupt": float(sum(r.messages_corrupt.sum() for r in rows)),
                "plan_age_max": float(ds["plan_age"].values.max()),
            }
        )
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper")
    p.add_argument("--link", choices=["none", "ideal", "acoustic"], default="acoustic")
    p.add_argument("--bit-rate", type=float, default=500.0)
    p.add_argument("--threshold", type=float, default=0.0)
    p.add_argument("--max-silence", type=int, default=20)
    p.add_argument("--loss", type=float, default=0.0)
    p.add_argument("--duration", type=float, default=None)
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--n-auv", type=int, default=None)
    args = p.parse_args(argv)
    base = (
        load_scenario(args.scenario)
        if args.scenario.endswith(".yaml")
        else builtin_scenario(args.scenario)
    )
    data = base.model_dump()
    if args.duration is not None:
        data["duration"] = args.duration
    scenario = type(base).model_validate(data)
    comm = None
    if args.link != "none":
        comm = CommSettings(
            kind=ChannelKind(args.link),
            acoustic=AcousticSettings(bit_rate=args.bit_rate, loss_probability=args.loss),
            trigger=TriggerSettings(threshold=args.threshold, max_silence=args.max_silence),
        )
    header = False
    for seed in args.seeds:
        row = run_once(scenario, comm, seed)
        if not header:
            print(",".join(row))
            header = True
        print(",".join(f"{v:.4g}" for v in row.values()), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
