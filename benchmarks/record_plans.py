"""Record the plans the vehicles broadcast in real closed-loop runs (docs/communication.md).

Every ``AgentStep.message.y_plan`` (Np x 5) posted to the exchange is kept, with its sender
and stamp, and written to one ``.npz`` file; :mod:`benchmarks.codec_error` measures the
plan codec's reconstruction error on them.

    python benchmarks/record_plans.py plans.npz --seeds 0 1 2 --duration 200
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from auvdmpc.config import builtin_scenario, load_scenario
from auvdmpc.network import Message
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import run_closed_loop


def record(scenario_name: str, seed: int, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Plans (M, Np, 5) and (sender, stamp) rows (M, 2) of one run."""
    base = (
        builtin_scenario(scenario_name)
        if not scenario_name.endswith(".yaml")
        else load_scenario(scenario_name)
    )
    scenario = type(base).model_validate({**base.model_dump(), "seed": seed, "duration": duration})
    setup = build_setup(scenario)
    setup.record_timings = False
    plans: list[np.ndarray] = []
    ids: list[tuple[int, int]] = []
    post = setup.exchange.post

    def keep(messages: list[Message]) -> None:
        for m in messages:
            if m.stamp >= 0 and m.active:
                plans.append(np.array(m.y_plan))
                ids.append((m.sender, m.stamp))
        post(messages)

    setup.exchange.post = keep  # type: ignore[method-assign]
    run_closed_loop(setup)
    return np.stack(plans), np.array(ids, dtype=np.int64)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--duration", type=float, default=200.0)
    args = parser.parse_args(argv)
    all_plans, all_ids = [], []
    for seed in args.seeds:
        plans, ids = record(args.scenario, seed, args.duration)
        all_plans.append(plans)
        all_ids.append(np.column_stack([np.full(len(ids), seed), ids]))
    np.savez_compressed(args.out, plans=np.concatenate(all_plans), ids=np.concatenate(all_ids))
    print(f"{sum(len(p) for p in all_plans)} plans -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
