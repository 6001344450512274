"""The measured claims of docs/navigation.md: many seeds of the navigation examples.

    python benchmarks/navigation_checks.py usbl_dvl --seeds 20
    python benchmarks/navigation_checks.py usbl_dropout --seeds 20
    python benchmarks/navigation_checks.py sweep --seeds 10
    python benchmarks/navigation_checks.py speed
    python benchmarks/navigation_checks.py figure --out docs/figures
    python benchmarks/navigation_checks.py results --example usbl_dvl --dir DIR
    python benchmarks/navigation_checks.py noise --dir DIR

``usbl_dvl`` / ``usbl_dropout`` run ``examples/navigation/<name>.yaml`` with seeds 0..N-1
(scheme a, 600 s) and print one markdown table: the formation error from the TRUE
positions after 60 s, the closest pair against r_s, the navigation error, the NEES (mean,
and the share of periods whose mean over every seed and AUV lies in its 95 % band), and,
for the dropout, how long after the fixes return the largest formation error takes to
fall back below 0.5 m. ``sweep`` runs usbl_dvl with the USBL noise 0.1, 0.5, 1 and 2 m
(the grid of examples/sweeps/navigation_usbl_noise.yaml, on seeds 0..N-1). ``speed``
times the closed loop of the paper scenario (scheme a) with and without navigation,
interleaved (CPU time of the thread, minimum of 7 each). ``figure`` writes the true and
estimated paths of seed 47 of usbl_dropout. ``results --example NAME --dir DIR`` prints
the table of an ``auvdmpc sweep`` of that example from its runs' result.nc files (exit 1
when a check fails: a run below r_s, the formation RMS after 60 s above 0.1 m or the
recovery after the fixes above 30 s, the pooled NEES inside its band in fewer than 90 %
of the periods or on one side of it in more than 5 %);
``noise --dir DIR`` that of the USBL-noise sweep (examples/sweeps/navigation_usbl_noise.yaml).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import xarray as xr

import auvdmpc
from auvdmpc.config.loader import with_overrides
from auvdmpc.metrics.navigation import (
    SETTLED_AFTER_S,
    fraction_in_band,
    navigation_metrics,
    navigation_position_errors,
    nees_band,
)
from auvdmpc.metrics.run import pair_distances, position_errors
from auvdmpc.results import load_result
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import ClosedLoopLogs, run_closed_loop

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "navigation"

#: Threshold and window of the dropout recovery check [m], [s].
RECOVERY_THRESHOLD_M = 0.5
RECOVERY_WINDOW_S = 30.0

#: The NEES check (as tests/test_navigation_filter.py): the pooled NEES inside its 95 %
#: band in at least this share of the periods, and on neither side in more than that.
NEES_INSIDE_MIN = 0.9
NEES_SIDE_MAX = 0.05

#: USBL noise levels of the sweep [m].
USBL_SIGMAS = (0.1, 0.5, 1.0, 2.0)


def _outage(scenario: auvdmpc.Scenario) -> tuple[float, float] | None:
    """(first start, last end) of the fix outages [s], None without any."""
    fix = scenario.navigation.fix
    if fix is None or not fix.outages:
        return None
    return min(a for a, _ in fix.outages), max(b for _, b in fix.outages)


def _recovery(t: np.ndarray, err: np.ndarray, end: float) -> float:
    """Seconds after ``end`` until ``err`` stays below the threshold (0: never above it)."""
    above = np.flatnonzero((err >= RECOVERY_THRESHOLD_M) & (t >= end))
    return 0.0 if above.size == 0 else float(t[above[-1]] - end + (t[1] - t[0]))


def _row(ds: xr.Dataset, outage: tuple[float, float] | None) -> list[float]:
    """One run's numbers of the table (from its result Dataset alone)."""
    m = navigation_metrics(ds)
    t = ds["time"].values
    dist, _ = pair_distances(ds)
    row = [
        m["rms_formation_error_settled_m"],
        m["max_formation_error_settled_m"],
        float(dist.min()),
        m["rms_navigation_error_settled_m"],
        m["max_navigation_error_settled_m"],
        float(np.mean(ds["nav_nees"].values[ds["period"].values >= SETTLED_AFTER_S])),
    ]
    if outage is not None:
        form = position_errors(ds).max(axis=1)
        nav = navigation_position_errors(ds).max(axis=1)
        window = (t >= outage[0]) & (t <= outage[1] + RECOVERY_WINDOW_S)
        row += [float(form[window].max()), float(nav[window].max())]
        row += [_recovery(t, form, outage[1]), _recovery(t, nav, outage[1])]
    return row


LABELS = (
    ("formation error RMS after 60 s (true positions) [m]", np.max),
    ("max formation error after 60 s [m]", np.max),
    ("closest pair [m]", np.min),
    ("navigation error RMS after 60 s [m]", np.max),
    ("max navigation error after 60 s [m]", np.max),
    ("mean NEES after 60 s (10 dof)", np.max),
    ("largest formation error from the outage to 30 s after it [m]", np.max),
    ("largest navigation error from the outage to 30 s after it [m]", np.max),
    (f"s until the formation error stays < {RECOVERY_THRESHOLD_M} m after the fixes", np.max),
    (f"s until the navigation error stays < {RECOVERY_THRESHOLD_M} m after the fixes", np.max),
)


def table(name: str, datasets: Iterable[xr.Dataset], scenario: auvdmpc.Scenario) -> int:
    """Print the markdown table of the runs; 0 if every acceptance check holds."""
    r_s = scenario.outer.collision.r_s
    outage = _outage(scenario)
    rows, nees_all = [], []
    for k, ds in enumerate(datasets):
        rows.append(_row(ds, outage))
        nees_all.append(ds["nav_nees"].values[ds["period"].values >= SETTLED_AFTER_S])
        print(f"run {k}: " + ", ".join(f"{v:.4g}" for v in rows[-1]), file=sys.stderr)
    arr = np.array(rows, dtype=float)
    runs = arr.shape[0]
    pooled = np.concatenate(nees_all, axis=1)
    lo, hi = nees_band(pooled.shape[1])
    print(f"| {name} ({runs} runs) | mean | worst |")
    print("|---|---|---|")
    for k, (label, pick) in enumerate(LABELS[: arr.shape[1]]):
        print(f"| {label} | {np.mean(arr[:, k]):.4g} | {pick(arr[:, k]):.4g} |")
    below = int(np.sum(arr[:, 2] < r_s))
    inside = fraction_in_band(pooled)
    mean = pooled.mean(axis=1)
    print(f"| runs below r_s = {r_s:g} m | {below} of {runs} | |")
    print(
        f"| periods after 60 s whose NEES, averaged over {pooled.shape[1]} AUV runs, lies in "
        f"its 95 % band [{lo:.2f}, {hi:.2f}] (below / above) | {inside:.1%} | "
        f"{np.mean(mean < lo):.1%} / {np.mean(mean > hi):.1%} |"
    )
    consistent = inside >= NEES_INSIDE_MIN and max(np.mean(mean < lo), np.mean(mean > hi)) <= (
        NEES_SIDE_MAX
    )
    ok = (
        below == 0
        and consistent
        and (np.max(arr[:, 0]) <= 0.1 if outage is None else np.max(arr[:, 8]) <= RECOVERY_WINDOW_S)
    )
    return 0 if ok else 1


def check(name: str, seeds: int) -> int:
    """Run seeds 0..seeds-1 of an example (scheme a) and print the table."""
    scenario = auvdmpc.load_scenario(EXAMPLES / f"{name}.yaml")
    datasets = (auvdmpc.simulate(scenario, seed=seed, scheme="a").dataset for seed in range(seeds))
    return table(name, datasets, scenario)


def from_results(name: str, directory: Path) -> int:
    """The table of a sweep's runs (DIR/runs/*/result.nc) of the example ``name``."""
    scenario = auvdmpc.load_scenario(EXAMPLES / f"{name}.yaml")
    folders = sorted(p.parent for p in directory.glob("runs/*/result.nc"))
    if not folders:
        print(f"error: no runs/*/result.nc under {directory}", file=sys.stderr)
        return 2
    return table(name, (load_result(folder)[0] for folder in folders), scenario)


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


def noise_results(directory: Path) -> int:
    """The USBL-noise table of ``auvdmpc sweep examples/sweeps/navigation_usbl_noise.yaml``.

    From each finished run's run.json (its noise level) and result.nc (formation error from
    the true positions, closest pair, navigation error, NEES after 60 s).
    """
    by_sigma: dict[float, list[list[float]]] = {}
    for folder in sorted(p.parent for p in directory.glob("runs/*/result.nc")):
        run = json.loads((folder / "run.json").read_text(encoding="utf-8"))
        sigma = float(run["values"]["navigation.fix.sigma"])
        by_sigma.setdefault(sigma, []).append(_row(load_result(folder)[0], None))
    if not by_sigma:
        print(f"error: no runs/*/result.nc under {directory}", file=sys.stderr)
        return 2
    print(
        "| USBL sigma [m] | runs | formation RMS after 60 s [m] (mean / worst) | "
        "navigation RMS after 60 s [m] (mean / worst) | closest pair [m] | mean NEES |"
    )
    print("|---|---|---|---|---|---|")
    for sigma in sorted(by_sigma):
        a = np.array(by_sigma[sigma])
        print(
            f"| {sigma:g} | {a.shape[0]} | {a[:, 0].mean():.3f} / {a[:, 0].max():.3f} | "
            f"{a[:, 3].mean():.3f} / {a[:, 3].max():.3f} | {a[:, 2].min():.2f} | "
            f"{a[:, 5].mean():.2f} |"
        )
    return 0


def _closed_loop_cpu(scenario: auvdmpc.Scenario) -> tuple[float, ClosedLoopLogs]:
    """CPU time of this thread for one closed loop (the setup built outside the timing)."""
    setup = build_setup(scenario)
    gc.collect()
    cpu = time.thread_time()
    logs = run_closed_loop(setup)
    return time.thread_time() - cpu, logs


def speed(repeats: int = 7) -> int:
    """The paper run (scheme a) with and without navigation, interleaved, min of ``repeats``.

    The closed loop alone (as ``auvdmpc bench``), CPU time of the thread: the machine is
    shared, and the minimum over interleaved repeats is the least disturbed pair.
    """
    paper = with_overrides(auvdmpc.builtin_scenario("paper"), {"scheme": "a"})
    nav = with_overrides(auvdmpc.load_scenario(EXAMPLES / "usbl_dvl.yaml"), {"scheme": "a"})
    for scenario in (paper, nav):  # compile everything once
        run_closed_loop(build_setup(with_overrides(scenario, {"duration": 5.0})))
    cases = (("truth (paper)", paper), ("navigation (usbl_dvl)", nav))
    best: dict[str, tuple[float, ClosedLoopLogs]] = {}
    for _ in range(repeats):
        for label, scenario in cases:
            cpu, logs = _closed_loop_cpu(scenario)
            print(f"{label}: {cpu:.3f} s CPU, {logs.wall_time:.3f} s wall", file=sys.stderr)
            if label not in best or cpu < best[label][0]:
                best[label] = (cpu, logs)
    print(f"load average at the end: {os.getloadavg()[0]:.1f} (1 min), {repeats} repeats")
    print(
        "| scheme a, 600 s, 4 AUVs | CPU [s] (min) | x real time (CPU) | wall of that run [s] | "
        "observers + filters, wall [s] |"
    )
    print("|---|---|---|---|---|")
    for label, scenario in cases:
        cpu, logs = best[label]
        print(
            f"| {label} | {cpu:.3f} | {scenario.duration / cpu:.0f} | {logs.wall_time:.3f} | "
            f"{logs.observer_time:.3f} |"
        )
    ratio = best[cases[1][0]][0] / best[cases[0][0]][0]
    print(f"navigation / truth CPU time: {ratio:.2f}")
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
    parser.add_argument(
        "what",
        choices=("usbl_dvl", "usbl_dropout", "sweep", "speed", "figure", "results", "noise"),
    )
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--example", choices=("usbl_dvl", "usbl_dropout"), default="usbl_dvl")
    parser.add_argument("--dir", type=Path, help="the --out folder of an auvdmpc sweep")
    parser.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = parser.parse_args(argv)
    if args.what == "speed":
        return speed()
    if args.what == "figure":
        return figure(args.out)
    if args.what == "sweep":
        return sweep(args.seeds)
    if args.what == "noise":
        if args.dir is None:
            parser.error("noise: --dir is required")
        return noise_results(args.dir)
    if args.what == "results":
        if args.dir is None:
            parser.error("results: --dir is required")
        return from_results(args.example, args.dir)
    return check(args.what, args.seeds)


if __name__ == "__main__":
    sys.exit(main())
