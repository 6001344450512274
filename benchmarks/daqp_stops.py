"""The QPs DAQP stops on at the configured tolerance, solved again offline (docs/decisions.md
"QP solver").

Runs scheme (c) on fresh starts of the paper scenario (robust rows), keeps a copy of every
QP on which DAQP stopped without an answer at ``solver.tolerance`` (the first of the two
solves of :meth:`auvdmpc.mpc.qp.DaqpWorkspace.solve`), then solves each copy again in a
new ``daqp.Model`` at :data:`auvdmpc.mpc.qp.RELAXED_PRIMAL_TOLERANCE`, from the warm start
and cold, and at DAQP's own default settings; prints the exit flags and how far the
answers' objectives and rows are from each other:

    python benchmarks/daqp_stops.py [--seeds S ...] [--duration 120]

The default seeds are four fresh starts of examples/sweeps/safety_fresh_starts.yaml
(draws 616, 1011, 1328 and 1678) on which DAQP stopped.
"""

from __future__ import annotations

import argparse
from collections import Counter
from typing import Any, NamedTuple

import daqp
import numpy as np

import auvdmpc.mpc.qp as qp
from auvdmpc.config import builtin_scenario, with_overrides
from auvdmpc.experiments.runner import simulate

SEEDS = (1172216118506989, 5218799419958240, 1805365637222336, 7254839048743262)


class Stopped(NamedTuple):
    """A copy of the arrays of a workspace whose first solve stopped, and how."""

    H: np.ndarray
    f: np.ndarray
    A: np.ndarray
    bupper: np.ndarray
    blower: np.ndarray
    warm: np.ndarray | None
    flag: int


def capture(seeds: list[int], duration: float) -> list[Stopped]:
    """Every stopped first solve of scheme (c) on these seeds."""
    stopped: list[Stopped] = []
    attempt = qp.DaqpWorkspace._attempt

    def recording(ws: qp.DaqpWorkspace, settings: dict[str, Any], warm: Any, rows: bool) -> Any:
        result = attempt(ws, settings, warm, rows)
        if settings is ws._settings and ws._retries(result[1]):
            arrays = (ws.H.copy(), ws.f.copy(), ws.A.copy(), ws.bupper.copy(), ws.blower.copy())
            stopped.append(Stopped(*arrays, None if warm is None else warm.copy(), result[1]))
        return result

    qp.DaqpWorkspace._attempt = recording  # type: ignore[method-assign]
    try:
        for seed in seeds:
            fields = {"seed": seed, "duration": duration, "outer.collision.form": "robust"}
            simulate(with_overrides(builtin_scenario("paper"), fields), scheme="c")
    finally:
        qp.DaqpWorkspace._attempt = attempt  # type: ignore[method-assign]
    return stopped


def solve(p: Stopped, settings: dict[str, Any], warm: bool) -> tuple[int, float, float]:
    """Exit flag, objective and largest row or bound violation of one fresh solve."""
    model = daqp.Model()
    model.settings = settings
    sense = np.zeros(p.bupper.shape[0], dtype=np.int32)
    args = (p.H, p.f, p.A, p.bupper, p.blower, sense)
    if warm and p.warm is not None:
        model.setup(*args, primal_start=p.warm)
    else:
        model.setup(*args)
    x, fval, flag, _ = model.solve()
    rows = np.concatenate([x, p.A @ x])
    violation = max(float(np.max(rows - p.bupper)), float(np.max(p.blower - rows)), 0.0)
    return int(flag), float(fval), violation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    parser.add_argument("--duration", type=float, default=120.0)
    args = parser.parse_args()
    if args.duration <= 0:
        parser.error(f"--duration: expected > 0, got {args.duration}")
    stopped = capture(args.seeds, args.duration)
    relaxed = {"iter_limit": 1000, "primal_tol": qp.RELAXED_PRIMAL_TOLERANCE}
    outcomes: Counter[tuple[str, int, int, int]] = Counter()
    worst_gap = worst_violation = 0.0
    for p in stopped:
        warm_flag, warm_f, warm_v = solve(p, relaxed, warm=True)
        cold_flag, _, cold_v = solve(p, relaxed, warm=False)
        default_flag, default_f, _ = solve(p, {}, warm=False)
        outcomes[(qp.daqp_status(p.flag), warm_flag, cold_flag, default_flag)] += 1
        if warm_flag == 1 and default_flag == 1:
            worst_gap = max(worst_gap, abs(warm_f - default_f) / max(abs(default_f), 1.0))
        worst_violation = max(worst_violation, warm_v if warm_flag == 1 else 0.0)
        worst_violation = max(worst_violation, cold_v if cold_flag == 1 else 0.0)
    print(f"{len(stopped)} stopped QPs on {len(args.seeds)} seeds, {args.duration:g} s each")
    print("| first stop | at 1e-6, warm | at 1e-6, cold | DAQP defaults | QPs |")
    print("|---|---|---|---|---|")
    for (first, warm_flag, cold_flag, default_flag), count in sorted(outcomes.items()):
        print(f"| {first} | {warm_flag} | {cold_flag} | {default_flag} | {count} |")
    print(
        f"largest relative objective gap, 1e-6 warm against DAQP defaults: {worst_gap:.1e}; "
        f"largest row or bound violation at 1e-6: {worst_violation:.1e}"
    )


if __name__ == "__main__":
    main()
