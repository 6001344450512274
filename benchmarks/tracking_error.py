"""How far the realised path departs from the outer plan (docs/safety.md "Measurements").

For every controller period k, vehicle i and lead l = 1..Np this records the plan
y_i(k+l|k) the vehicle broadcast and compares it with the position it really reached,
read from the run's logged ``eta`` (the result Dataset's samples at the period
instants):

* ``lead[l]``: ||p_i(k+l) - y_i(k+l|k)|| (the plan's error l periods ahead);
* ``one_period``: the lead-1 error, the tube a collision row at the next sample needs;
* ``within``: the largest distance, over the logged samples inside period k, between the
  real path and the straight segment from eta_i(k) to y_i(k+1|k) (the outer model moves
  on that segment, eq. (19)), the tube between samples;
* ``plan_change[l]``: ||y_i(k+l|k) - y_i(k+l|k-1) - e_i(k)||, with e_i(k) = p_i(k) -
  y_i(k|k-1): how far a new plan departs from the previous one translated by the
  re-anchoring (what a receiver of the old plan does not know);
* ``heading_anchor``: |theta(k+1) - theta(k+1|k)| + |psi(k+1) - psi(k+1|k)| [rad] (the
  attitude re-anchoring of each new plan);
* ``v_error``: |v_cmd(k) - nu(k+1)| over (u, v, w) (what the inner loop missed by the end
  of the period) and the largest realised speed ||nu[:3]||.

Usage::

    python benchmarks/tracking_error.py --seeds 100 --duration 120 --schemes a b c
    python benchmarks/tracking_error.py --paper            # the paper scenario, 600 s

Prints one table per scheme (quantiles and maxima over every vehicle and period) and
writes it as JSON with ``--json FILE``. The plans are captured by wrapping each agent's
``step`` (this script only observes; it changes nothing in the run).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np

from auvdmpc.config import builtin_scenario, with_overrides
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import run_closed_loop, trim

QUANTILES = (0.5, 0.9, 0.99, 0.999, 1.0)


def _capture(setup: Any) -> dict[int, list[np.ndarray]]:
    """Wrap every agent's step to keep its broadcast plans (positions) by period."""
    plans: dict[int, list[np.ndarray]] = {i: [] for i in range(len(setup.agents))}
    for i, agent in enumerate(setup.agents):
        original = agent.step

        def step(*args: Any, _orig: Any = original, _i: int = i, **kwargs: Any) -> Any:
            out = _orig(*args, **kwargs)
            plans[_i].append(np.array(out.message.y_plan))
            return out

        agent.step = step  # type: ignore[method-assign]
    return plans


def measure_run(scenario: Any, scheme: str) -> dict[str, np.ndarray]:
    """The error samples of one run (flat arrays; see the module docstring)."""
    setup = build_setup(scenario, scheme=scheme, collision=True)
    plans = _capture(setup)
    logs = run_closed_loop(setup)
    _, _, arrays = trim(logs)
    per = round(setup.controller_period / (setup.plant_step * setup.log_every))
    eta = arrays["eta"]  # (samples, N, 5): state at the start of each logged step
    nu = arrays["nu"]
    v_cmd = arrays["v_cmd"]
    n_periods = logs.periods_done
    n_auv = len(setup.agents)
    Np = setup.horizon
    lead: list[list[float]] = [[] for _ in range(Np)]
    change: list[list[float]] = [[] for _ in range(Np)]
    within: list[float] = []
    v_err: list[float] = []
    att: list[float] = []
    speed: list[float] = []
    real = eta[::per, :, :3]  # positions at the period instants k = 0, 1, ...
    attitude = eta[::per, :, 3:5]
    n_real = real.shape[0]
    for i in range(n_auv):
        full = np.array(plans[i])  # (periods, Np, 5): y_i(k+l|k)
        P = full[:, :, :3]
        n_a = min(n_periods, n_real - 1)
        d_att = attitude[1 : n_a + 1, i] - full[:n_a, 0, 3:5]
        d_att = (d_att + np.pi) % (2 * np.pi) - np.pi
        att.extend(np.abs(d_att).sum(axis=1))
        for l in range(1, Np + 1):
            n_k = min(n_periods, n_real - l)
            if n_k > 0:
                lead[l - 1].extend(np.linalg.norm(real[l : l + n_k, i] - P[:n_k, l - 1], axis=1))
        # plan change: new plan minus the previous one translated by the re-anchoring
        anchor = real[1:n_periods, i] - P[: n_periods - 1, 0]
        diff = P[1:n_periods, : Np - 1] - P[: n_periods - 1, 1:] - anchor[:, None, :]
        for l in range(1, Np):
            change[l - 1].extend(np.linalg.norm(diff[:, l - 1], axis=1))
        n_k = min(n_periods, (eta.shape[0] - 1) // per)
        frac = (np.arange(per + 1) / per)[None, :, None]
        idx = np.arange(n_k)[:, None] * per + np.arange(per + 1)[None, :]
        path = eta[idx, i, :3]  # (n_k, per + 1, 3)
        start = path[:, :1]
        segment = start + frac * (P[:n_k, None, 0] - start)
        within.extend(np.linalg.norm(path - segment, axis=2).max(axis=1))
        cmd = v_cmd[np.arange(n_k) * per, i, :3]
        ok = np.all(np.isfinite(cmd), axis=1)
        v_err.extend(np.linalg.norm(cmd - nu[(np.arange(n_k) + 1) * per, i, :3], axis=1)[ok])
        speed.append(float(np.linalg.norm(nu[:, i, :3], axis=1).max()))
    return {
        "lead": np.array([np.array(x) for x in lead], dtype=object),
        "change": np.array([np.array(x) for x in change], dtype=object),
        "within": np.array(within),
        "v_error": np.array(v_err),
        "speed": np.array(speed),
        "heading_anchor": np.array(att),
    }


def _q(values: np.ndarray) -> list[float]:
    if values.size == 0:
        return [float("nan")] * len(QUANTILES)
    return [float(np.quantile(values, q)) for q in QUANTILES]


def summarise(runs: list[dict[str, np.ndarray]], Np: int) -> dict[str, Any]:
    """Quantiles over every vehicle and period of every run."""
    lead = [np.concatenate([r["lead"][l] for r in runs]) for l in range(Np)]
    change = [np.concatenate([r["change"][l] for r in runs]) for l in range(Np - 1)]
    return {
        "quantiles": list(QUANTILES),
        "lead": {str(l + 1): _q(lead[l]) for l in range(Np)},
        "plan_change": {str(l + 1): _q(change[l]) for l in range(Np - 1)},
        "within": _q(np.concatenate([r["within"] for r in runs])),
        "v_error": _q(np.concatenate([r["v_error"] for r in runs])),
        "heading_anchor": _q(np.concatenate([r["heading_anchor"] for r in runs])),
        "speed_max": float(np.max(np.concatenate([r["speed"] for r in runs]))),
        "runs": len(runs),
    }


def _print(scheme: str, s: dict[str, Any]) -> None:
    head = " ".join(f"{'q' + str(q):>8}" for q in s["quantiles"])
    print(f"\nscheme {scheme}: {s['runs']} runs  (metres; v_error m/s)")
    print(f"{'':>16} {head}")
    for name in ("within", "v_error", "heading_anchor"):
        print(f"{name:>16} " + " ".join(f"{v:8.3f}" for v in s[name]))
    for l in ("1", "2", "4", "8", "12", "16", "20"):
        if l in s["lead"]:
            print(f"{'lead ' + l:>16} " + " ".join(f"{v:8.3f}" for v in s["lead"][l]))
    for l in ("1", "2", "4", "8", "12", "16", "19"):
        if l in s["plan_change"]:
            print(f"{'change ' + l:>16} " + " ".join(f"{v:8.3f}" for v in s["plan_change"][l]))
    print(f"{'max speed':>16} {s['speed_max']:8.3f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100, help="fresh random starts per scheme")
    parser.add_argument("--first-seed", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=120.0)
    parser.add_argument("--schemes", nargs="+", default=["a", "b", "c"])
    parser.add_argument("--paper", action="store_true", help="the paper scenario only (600 s)")
    parser.add_argument("--set", nargs="*", default=[], help="scenario overrides path=value")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    base = builtin_scenario("paper")
    overrides: dict[str, Any] = {}
    for item in args.set:
        path, _, value = item.partition("=")
        overrides[path] = json.loads(value)
    out: dict[str, Any] = {}
    for scheme in args.schemes:
        runs = []
        t0 = time.perf_counter()
        seeds = [base.seed] if args.paper else range(args.first_seed, args.first_seed + args.seeds)
        for seed in seeds:
            fields = dict(overrides)
            fields["seed"] = int(seed)
            if not args.paper:
                fields["duration"] = args.duration
            runs.append(measure_run(with_overrides(base, fields), scheme))
        Np = len(runs[0]["lead"])
        out[scheme] = summarise(runs, Np)
        _print(scheme, out[scheme])
        print(f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
