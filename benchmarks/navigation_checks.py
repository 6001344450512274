"""The measured claims of docs/navigation.md: many seeds of the navigation examples.

    python benchmarks/navigation_checks.py usbl_dvl --seeds 20
    python benchmarks/navigation_checks.py usbl_dropout --seeds 20
    python benchmarks/navigation_checks.py sweep --seeds 10
    python benchmarks/navigation_checks.py speed
    python benchmarks/navigation_checks.py figure --out docs/figures

``usbl_dvl`` / ``usbl_dropout`` run ``examples/navigation/<name>.yaml`` with seeds 0..N-1
(scheme a, 600 s) and print one markdown table: the formation error from the TRUE
positions after 60 s, the closest pair against r_s, the navigation error, the NEES (mean,
and the share of periods whose mean over every seed and AUV lies in its 95 % band), and,
for the dropout, how long after the fixes return the largest formation error takes to
fall back below 0.5 m. ``sweep`` runs usbl_dvl with the USBL noise 0.1, 0.5, 1 and 2 m
(the grid of examples/sweeps/navigation_usbl_noise.yaml, on seeds 0..N-1). ``speed``
times the paper scenario (scheme a) with and without navigation (best of 3, wall and CPU
time). ``figure`` writes the true and estimated paths
of seed 47 of usbl_dropout.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import auvdmpc
from auvdmpc.config.loader import with_overrides
from auvdmpc.metrics.navigation import fraction_in_band, nees_band
from auvdmpc.metrics.run import pair_distances, position_errors

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "navigation"

#: Threshold and window of the dropout recovery check [m], [s].
RECOVERY_THRESHOLD_M = 0.5

#: USBL noise levels of the sweep [m].
USBL_SIGMAS = (0.1, 0.5, 1.0, 2.0)


def _outage_end(scenario: auvdmpc.Scenario) -> float | None:
    fix = scenario.navigation.fix
    return max(end for _, end in fix.outages) if fix is not None and fix.outages else None


def check(name: str, seeds: int) -> int:
    """Run ``seeds`` seeds of an example and print the table; 0 if every check holds."""
    scenario = auvdmpc.load_scenario(EXAMPLES / f"{name}.yaml")
    r_s = scenario.outer.collision.r_s
    end = _outage_end(scenario)
    rows, nees_all = [], []
    for seed in range(seeds):
        run = auvdmpc.simulate(scenario, seed=seed, scheme="a")
        ds, m = run.dataset, run.metrics
        t = ds["time"].values
        dist, _ = pair_distances(ds)
        recovery = float("nan")
        if end is not None:
            worst = position_errors(ds).max(axis=1)
            above = np.flatnonzero((worst >= RECOVERY_THRESHOLD_M) & (t >= end))
            recovery = 0.0 if above.size == 0 else float(t[above[-1]] - end + (t[1] - t[0]))
        nees_all.append(ds["nav_nees"].values[ds["period"].values >= 60.0])
        rows.append(
            (
                seed,
                m["rms_formation_error_settled_m"],
                m["max_formation_error_settled_m"],
                float(dist.min()),
                m["rms_navigation_error_settled_m"],
                m["mean_nees"],
                recovery,
            )
        )
        print(f"seed {seed}: " + ", ".join(f"{v:.4g}" for v in rows[-1][1:]), file=sys.stderr)
    arr = np.array(rows, dtype=float)
    pooled = np.concatenate(nees_all, axis=1)
    lo, hi = nees_band(pooled.shape[1])
    print(f"| {name} ({seeds} seeds) | mean | worst |")
    print("|---|---|---|")
    labels = (
        "formation error RMS after 60 s (true positions) [m]",
        "max formation error after 60 s [m]",
        "closest pair [m]",
        "navigation error RMS after 60 s [m]",
        "mean NEES (10 dof)",
        f"seconds until the formation error < {RECOVERY_THRESHOLD_M} m after the fixes return",
    )
    worst = (np.max, np.max, np.min, np.max, np.max, np.max)
    for k, (label, pick) in enumerate(zip(labels, worst, strict=True)):
        if end is None and k == 5:
            continue
        print(f"| {label} | {np.mean(arr[:, k + 1]):.4g} | {pick(arr[:, k + 1]):.4g} |")
    below = int(np.sum(arr[:, 3] < r_s))
    inside = fraction_in_band(pooled)
    print(f"| runs below r_s = {r_s:g} m | {below} of {seeds} | |")
    print(
        f"| periods after 60 s whose NEES, averaged over {pooled.shape[1]} AUV runs, lies in "
        f"its 95 % band [{lo:.2f}, {hi:.2f}] | {inside:.1%} | |"
    )
    ok = below == 0 and (np.max(arr[:, 1]) <= 0.1 if end is None else np.max(arr[:, 6]) <= 30.0)
    return 0 if ok else 1


def sweep(seeds: int) -> int:
    """usbl_dvl over the USBL noise grid: formation and navigation error per noise level."""
    base = auvdmpc.load_scenario(EXAMPLES / "usbl_dvl.yaml")
    print(
        f"| USBL sigma [m] ({seeds} seeds) | formation RMS after 60 s [m] (mean / worst) | "
        "navigation RMS after 60 s [m] | closest pair [m] | mean NEES |"
    )
    print("|---|---|---|---|---|")
    for sigma in USBL_SIGMAS:
        scenario = with_overrides(base, {"navigation.fix.sigma": sigma})
        rows = []
        for seed in range(seeds):
            run = auvdmpc.simulate(scenario, seed=seed, scheme="a")
            m = run.metrics
            rows.append(
                (
                    m["rms_formation_error_settled_m"],
                    m["rms_navigation_error_settled_m"],
                    m["min_pair_distance_m"],
                    m["mean_nees"],
                )
            )
        a = np.array(rows)
        print(
            f"| {sigma:g} | {a[:, 0].mean():.3f} / {a[:, 0].max():.3f} | {a[:, 1].mean():.3f} | "
            f"{a[:, 2].min():.2f} | {a[:, 3].mean():.2f} |"
        )
    return 0


def speed(repeats: int = 3) -> int:
    """Best-of-``repeats`` wall and CPU time of the paper run, scheme a, with and without."""
    paper = auvdmpc.builtin_scenario("paper")
    nav = auvdmpc.load_scenario(EXAMPLES / "usbl_dvl.yaml")
    auvdmpc.simulate(nav, duration=5.0)  # compile everything once
    print("| scheme a, 600 s, 4 AUVs | wall [s] | CPU [s] | x real time (wall) | x (CPU) |")
    print("|---|---|---|---|---|")
    for label, scenario in (("truth (paper)", paper), ("navigation (usbl_dvl)", nav)):
        best_wall = best_cpu = float("inf")
        for _ in range(repeats):
            w0, c0 = time.perf_counter(), time.process_time()
            auvdmpc.simulate(scenario, scheme="a")
            best_wall = min(best_wall, time.perf_counter() - w0)
            best_cpu = min(best_cpu, time.process_time() - c0)
        d = scenario.duration
        print(
            f"| {label} | {best_wall:.2f} | {best_cpu:.2f} | {d / best_wall:.0f} | "
            f"{d / best_cpu:.0f} |"
        )
    return 0


def figure(out: Path) -> int:
    """The true and estimated paths of seed 47 of usbl_dropout (PNG)."""
    from auvdmpc.navigation.figure import true_and_estimated_paths

    scenario = auvdmpc.load_scenario(EXAMPLES / "usbl_dropout.yaml")
    ds = auvdmpc.simulate(scenario, seed=47, scheme="a").dataset
    fix = scenario.navigation.fix
    fig = true_and_estimated_paths(
        ds["time"].values,
        ds["eta"].values,
        ds["eta_hat"].values,
        ds["eta_hat_std"].values,
        outages=[] if fix is None else [tuple(w) for w in fix.outages],
        bound_sigmas=scenario.navigation.bound_sigmas,
        title="usbl_dropout, seed 47, scheme (a): true (solid) and estimated (dashed)",
    )
    out.mkdir(parents=True, exist_ok=True)
    path = out / "navigation_paths.png"
    fig.savefig(path, dpi=120)
    print(path)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("what", choices=("usbl_dvl", "usbl_dropout", "sweep", "speed", "figure"))
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = parser.parse_args(argv)
    if args.what == "speed":
        return speed()
    if args.what == "figure":
        return figure(args.out)
    if args.what == "sweep":
        return sweep(args.seeds)
    return check(args.what, args.seeds)


if __name__ == "__main__":
    sys.exit(main())
