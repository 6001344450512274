"""Collision avoidance beyond one seed: many random initial conditions, with and without CA.

The acceptance check of docs/decisions.md "Outer loop": over 50 seeded random initial
conditions from the Section 4 ranges (80 s each, schemes (a) and (b)) no pair is ever
closer than r_s with collision avoidance; without it the same draws show how many pairs
would have come closer. Runs are independent, so they are spread over worker processes;
each result depends only on (seed, scheme, CA), never on the number of workers.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from auvdmpc.config import Scenario, parse_scenario, scenario_to_yaml
from auvdmpc.experiments.runner import simulate


@dataclass(frozen=True)
class CheckCase:
    """One run of the check."""

    seed: int
    scheme: str
    collision: bool


def _run_case(scenario_yaml: str, case: CheckCase, duration: float) -> dict[str, Any]:
    scenario = parse_scenario(scenario_yaml)
    run = simulate(
        scenario,
        scheme=case.scheme,
        seed=case.seed,
        duration=duration,
        collision=case.collision,
    )
    m = run.metrics
    return {
        "seed": case.seed,
        "scheme": case.scheme,
        "collision_avoidance": case.collision,
        "complete": m["complete"],
        "min_pair_distance_m": m["min_pair_distance_m"],
        "time_below_safe_distance_s": m["time_below_safe_distance_s"],
        "max_slack": m["max_slack"],
        "qp_fallbacks": m["qp_fallbacks"],
        "max_tau_violation": m["max_tau_violation"],
        "max_velocity_violation": m["max_velocity_violation"],
    }


def collision_check(
    scenario: Scenario,
    *,
    seeds: Sequence[int] = tuple(range(50)),
    duration: float = 80.0,
    schemes: Sequence[str] = ("a", "b"),
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run every (seed, scheme) with and without collision avoidance.

    Returns
    -------
    dict
        ``rows`` (one dict per run), ``r_s``, ``n_seeds``, ``duration`` and ``schemes``:
        per scheme, the number of seeds with some pair closer than r_s with CA
        (``seeds_below_r_s_with``) and without (``seeds_below_r_s_without``), and the
        worst minimum distance of each.
    """
    cases = [CheckCase(s, sch, ca) for sch in schemes for s in seeds for ca in (True, False)]
    text = scenario_to_yaml(scenario)
    rows: list[dict[str, Any]] = []
    if workers <= 1:
        for n, case in enumerate(cases, 1):
            rows.append(_run_case(text, case, duration))
            if progress is not None:
                progress(n, len(cases))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(_run_case, text, case, duration) for case in cases]
            for n, fut in enumerate(futures, 1):
                rows.append(fut.result())
                if progress is not None:
                    progress(n, len(cases))
    r_s = scenario.outer.collision.r_s
    summary: dict[str, dict[str, Any]] = {}
    for sch in schemes:
        with_ca = [r for r in rows if r["scheme"] == sch and r["collision_avoidance"]]
        without = [r for r in rows if r["scheme"] == sch and not r["collision_avoidance"]]
        d_with = np.array([r["min_pair_distance_m"] for r in with_ca])
        d_without = np.array([r["min_pair_distance_m"] for r in without])
        summary[sch] = {
            "seeds_below_r_s_with": int((d_with < r_s).sum()),
            "seeds_below_r_s_without": int((d_without < r_s).sum()),
            "worst_min_distance_with_m": float(d_with.min()),
            "worst_min_distance_without_m": float(d_without.min()),
            "worst_seed_with": int(with_ca[int(d_with.argmin())]["seed"]),
            "max_slack_with": float(max(r["max_slack"] for r in with_ca)),
            "incomplete_runs": int(sum(not r["complete"] for r in with_ca + without)),
        }
    return {
        "n_seeds": len(seeds),
        "seeds": list(seeds),
        "duration": duration,
        "r_s": r_s,
        "schemes": summary,
        "rows": rows,
    }
