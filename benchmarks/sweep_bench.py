"""Parallel efficiency of ``auvdmpc sweep`` on a 2-worker Dask LocalCluster.

The sweep: the paper scenario (Section 4, four AUVs), 20 random initial conditions from the
Section 4 ranges, schemes (a) and (b): 40 runs of ``--duration`` seconds (default 120 s),
each writing result.nc and metrics.json. It is run once in this process, one run after the
other (:func:`auvdmpc.experiments.sweep.run_sweep_serial`, the serial time T1), and once on
a LocalCluster of 2 worker processes with one thread each (T2). Parallel efficiency is
T1 / (2 T2). Both sides are warm: this process and every worker have loaded the numba
cache and run one short simulation first; the cluster's start-up (a few seconds, paid once
per sweep) is reported separately, with the efficiency it leaves end to end. The two are
repeated alternately (``--repeats``) and the fastest of each is kept, so load from other
processes on a shared machine biases the figure less; a pure-Python loop run alone and two
at once gives the machine's own 2-process efficiency, the ceiling of any parallel program
there. The script also checks that both executions gave the same metrics (wall-clock
timings excepted).

Run: ``python benchmarks/sweep_bench.py [--duration S] [--workers N] [--repeats K]``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import tempfile
import time
from pathlib import Path

from auvdmpc.config.sweep import Sweep, parse_sweep
from auvdmpc.experiments.sweep import TIMING_METRICS, WORKER_ENV, run_sweep, run_sweep_serial

SWEEP = """
name: efficiency-benchmark
base: paper
schemes: [a, b]
duration: {duration}
random:
  count: 20
  seed: 2023
"""


def warm_up() -> None:
    """One short run: numba cache loaded and every module imported."""
    from auvdmpc import builtin_scenario, simulate

    simulate(builtin_scenario("paper"), duration=1.0)


def spin(iterations: int = 20_000_000) -> float:
    """Wall time of a pure-Python loop [s] (the calibration's unit of work)."""
    start = time.perf_counter()
    total = 0
    for i in range(iterations):
        total += i
    return time.perf_counter() - start


def raw_efficiency(repeats: int) -> float:
    """What the machine itself allows: T(one loop alone) / T(two loops at once), best of each.

    2 cores that are really free give 1.0; hyperthreads or other load give less, and no
    parallel program can beat it.
    """
    from concurrent.futures import ProcessPoolExecutor

    alone, pair = [], []
    with ProcessPoolExecutor(max_workers=2) as pool:
        list(pool.map(spin, [1000, 1000]))  # start both processes
        for _ in range(repeats):
            alone.append(spin())
            start = time.perf_counter()
            list(pool.map(spin, [20_000_000, 20_000_000]))
            pair.append(time.perf_counter() - start)
    return min(alone) / min(pair)


def _metrics(out: Path, run_id: str) -> dict[str, object]:
    raw = json.loads((out / "runs" / run_id / "metrics.json").read_text(encoding="utf-8"))
    return {k: v for k, v in raw.items() if k not in TIMING_METRICS}


def measure(sweep: Sweep, workers: int, repeats: int, folder: Path) -> dict[str, list[float]]:
    """Serial and parallel wall times of ``sweep`` [s], ``repeats`` times each, alternating.

    The machine may be shared: alternating the two and keeping the fastest of each
    estimates what an otherwise idle machine gives.
    """
    from distributed import Client, LocalCluster

    warm_up()
    times: dict[str, list[float]] = {"serial": [], "parallel": [], "startup": [], "mismatches": []}
    start = time.perf_counter()
    with (
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.ERROR,
            env=WORKER_ENV,
        ) as cluster,
        Client(cluster) as client,
    ):
        client.run(warm_up)
        times["startup"].append(time.perf_counter() - start)
        for k in range(repeats):
            serial, parallel = folder / f"serial-{k}", folder / f"parallel-{k}"
            start = time.perf_counter()
            run_sweep_serial(sweep, serial)
            times["serial"].append(time.perf_counter() - start)
            start = time.perf_counter()
            run_sweep(sweep, parallel, client=client)
            times["parallel"].append(time.perf_counter() - start)
            times["mismatches"].append(
                float(
                    sum(
                        _metrics(serial, run.run_id) != _metrics(parallel, run.run_id)
                        for run in sweep.runs
                    )
                )
            )
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=120.0, help="seconds per run")
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    parser.add_argument("--repeats", type=int, default=3, help="alternating repetitions")
    args = parser.parse_args()
    sweep = parse_sweep(SWEEP.format(duration=args.duration))
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as folder:
        times = measure(sweep, args.workers, args.repeats, Path(folder))
    machine = raw_efficiency(args.repeats)
    n = len(sweep.runs)
    serial, parallel, startup = min(times["serial"]), min(times["parallel"]), times["startup"][0]
    print(f"{n} runs of {args.duration:g} s (paper scenario, 4 AUVs, schemes a and b)")
    print(f"1-minute load average before: {load_before:.2f}, after: {os.getloadavg()[0]:.2f}")
    print("serial [s]:   " + ", ".join(f"{t:.2f}" for t in times["serial"]))
    print(f"{args.workers} workers [s]: " + ", ".join(f"{t:.2f}" for t in times["parallel"]))
    print(
        f"fastest: serial {serial:.2f} s ({serial / n:.3f} s/run), {args.workers} workers "
        f"{parallel:.2f} s; cluster start + warm-up {startup:.2f} s"
    )
    print(
        f"parallel efficiency T1 / ({args.workers} T{args.workers}): "
        f"{serial / (args.workers * parallel):.3f}"
    )
    print(f"end to end, start-up included: {serial / (args.workers * (parallel + startup)):.3f}")
    print(f"the machine's own 2-process efficiency (pure-Python loop): {machine:.3f}")
    print(f"runs whose metrics differ between serial and parallel: {sum(times['mismatches']):g}")


if __name__ == "__main__":
    main()
