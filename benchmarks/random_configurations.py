"""Random configurations: fleets, formations, links and faults drawn at random, short runs
(docs/safety.md "Beyond the acceptance cases").

Where benchmarks/unseen_cases.py runs named cases, this draws each run's configuration
from one seeded generator: a base scenario (the paper, the 16-vehicle figure eight, the
navigation example, REMUS 100, the survey in a current), a scheme, a formation (kind and
size), r_s, and a link: the ideal exchange with delays and losses, an acoustic TDMA link
at 80 to 1000 bit/s with the broadcast commitment of examples/comm (schemes a and b),
random access, or an event trigger. Every run must either be refused with a clear error
(a ScenarioError, a combination the scenario rules out) or complete; prints one line per
run (the closest pair from the logged positions against r_s) and a summary, and exits 1
when a run raised anything else or came below r_s.

    python benchmarks/random_configurations.py [--runs 100] [--seed 1] [--duration 60]
        [--links acoustic] [--schemes ab]
"""

from __future__ import annotations

import argparse
import random
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np
from unseen_cases import ACOUSTIC, ACOUSTIC_C  # the link of examples/comm (benchmarks/ on the path)

from auvdmpc.config import Scenario, ScenarioError, builtin_scenario, load_scenario, with_overrides
from auvdmpc.experiments.runner import simulate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
BASES = {
    "paper": None,
    "grid16": EXAMPLES / "grid16_lemniscate.yaml",
    "navigation": EXAMPLES / "navigation" / "usbl_dvl.yaml",
    "remus": EXAMPLES / "remus100.yaml",
    "survey": EXAMPLES / "waypoints_current.yaml",
}
LINKS = ("ideal", "faults", "acoustic", "aloha", "event")
BIT_RATES = (80.0, 200.0, 500.0, 1000.0)
FORMATIONS = ("line", "wedge", "circle", "grid")


def link_fields(rng: random.Random, link: str, scheme: str) -> dict[str, Any]:
    """The overrides of one link; scheme (c) gets no broadcast commitment (it keeps none)."""
    if link == "faults":
        return {
            "faults.comm.loss_probability": rng.choice((0.0, 0.3, 0.6)),
            "faults.comm.burst_length": rng.choice((1, 5)),
            "faults.comm.delay_periods": rng.choice((0, 2, 8)),
        }
    if link == "acoustic":
        link = ACOUSTIC_C if scheme == "c" else ACOUSTIC
        return {**link, "comm.acoustic.bit_rate": rng.choice(BIT_RATES)}
    if link == "aloha":
        return {
            "comm.channel": "acoustic",
            "comm.acoustic.mac": "aloha",
            "comm.acoustic.bit_rate": 1000.0,
        }
    if link == "event":
        return {"comm.trigger.threshold": 0.3, "comm.trigger.max_silence": 10}
    return {}


def draw(
    rng: random.Random, links: tuple[str, ...], schemes: str, duration: float
) -> tuple[str, str, dict[str, Any]]:
    """One configuration: its base, its scheme and its overrides."""
    base, scheme = rng.choice(sorted(BASES)), rng.choice(schemes)
    fields: dict[str, Any] = {"seed": rng.randrange(2**40), "duration": duration}
    if rng.random() < 0.7:
        fields |= {"formation.kind": rng.choice(FORMATIONS), "formation.n_auv": rng.randint(2, 8)}
    r_s = rng.choice((2.0, 3.0, 5.0))
    fields |= {"outer.collision.r_s": r_s, "initial.min_separation": max(r_s, 4.0)}
    fields |= link_fields(rng, rng.choice(links), scheme)
    return base, scheme, fields


def closest_pair(eta: np.ndarray) -> float:
    """The smallest distance between two vehicles over the logged positions (time, N, >= 3)."""
    p = eta[:, :, :3]
    d = np.linalg.norm(p[:, :, None, :] - p[:, None, :, :], axis=-1)
    n = d.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    return float(d.min())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--duration", type=float, default=60.0, help="s per run")
    p.add_argument("--links", nargs="+", choices=LINKS, default=list(LINKS))
    p.add_argument("--schemes", default="abc", help="letters to draw from (default abc)")
    args = p.parse_args(argv)
    if not args.schemes or set(args.schemes) - set("abc"):
        p.error(f"--schemes: expected letters of 'abc', got {args.schemes!r}")
    rng = random.Random(args.seed)
    bases: dict[str, Scenario] = {
        name: builtin_scenario("paper") if path is None else load_scenario(path)
        for name, path in BASES.items()
    }
    refused = below = raised = ran = 0
    for run in range(args.runs):
        base, scheme, fields = draw(rng, tuple(args.links), args.schemes, args.duration)
        try:
            scenario = with_overrides(bases[base], fields)
        except ScenarioError as exc:
            refused += 1
            print(f"[{run}] refused: {exc}")
            continue
        t0 = time.perf_counter()
        try:
            result = simulate(scenario, scheme=scheme)
        except Exception:  # a finding: print it and go on
            raised += 1
            print(f"[{run}] RAISED {base} {scheme} {fields}")
            traceback.print_exc()
            continue
        ran += 1
        closest, r_s = closest_pair(result.dataset["eta"].values), scenario.outer.collision.r_s
        below += closest < r_s
        tag = "BELOW r_s" if closest < r_s else "ok"
        wall = time.perf_counter() - t0
        print(
            f"[{run}] {tag}: closest {closest:.2f} m, r_s {r_s:g} m, {base} ({scheme}), "
            f"{wall:.1f} s, {fields}"
        )
    print(
        f"{args.runs} configurations: {ran} ran, {refused} refused, {raised} raised, "
        f"{below} below r_s"
    )
    return 1 if raised or below else 0


if __name__ == "__main__":
    raise SystemExit(main())
