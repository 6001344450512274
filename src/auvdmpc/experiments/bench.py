"""``auvdmpc bench``: the speed benchmark of issue "Speed", in one process, one table, one JSON.

Sections (each a key of the result):

``schemes``
    Schemes (a), (b), (c) on the paper scenario (600 s): wall time of the whole closed
    loop, real-time factor, the closed loop's own buckets (controllers, plant, observers,
    logging), QP solves with their median and 99th-percentile solver time, peak RSS.
``reference``
    The same controllers, on the states recorded in a paper run, once with the fast path
    (DAQP on the exact blocks of :mod:`auvdmpc.mpc.blocks`) and once with the cvxpy
    reference formulation of the same QPs (:class:`auvdmpc.mpc.qp.CvxpyReference`): time
    per period of the fleet, the ratio, and how far the two commands are apart.
``floor``
    On the fast replay: the controllers' time against the time spent inside the QP solver
    (the calls of :class:`auvdmpc.mpc.blocks.BlockSolver` or of DAQP; everything else is
    overhead), against the solver time the controllers report, and against the time DAQP
    alone takes for the same QPs unsplit (the calls of the ``whole`` replay).
``scaling``
    N = 4 ... 256 vehicles in a grid formation with collision avoidance on: controller time
    per vehicle per period and its growth with N, real-time factor, peak RSS.
``cold_start``
    The first run in a fresh process, with the numba cache on disk and (full run only)
    with an empty cache, so that every kernel is compiled.

Timings are wall clock (``time.perf_counter``) on a machine that others may share: the
system load is recorded with every section, every figure is a median over repeats, and
ratios are the figures to compare. Nothing here asserts a time.
"""

from __future__ import annotations

import copy
import gc
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import psutil
from numpy.typing import NDArray

from auvdmpc.config import Scenario, builtin_scenario, with_overrides
from auvdmpc.formation import formation_offsets
from auvdmpc.mpc import (
    DaqpSolver,
    InnerLoop,
    InnerLoopSettings,
    OuterLoop,
    OuterLoopSettings,
    QpProblem,
    QpSolution,
    SingleLoop,
    SingleLoopSettings,
    make_solver,
)
from auvdmpc.sim.build import build_setup, controller_settings
from auvdmpc.sim.closed_loop import ClosedLoopLogs, run_closed_loop

FloatArray = NDArray[np.float64]
Progress = Callable[[str, int, int], None]

#: Version of the JSON layout written by :func:`write_bench`.
BENCH_SCHEMA = "auvdmpc-bench/1"
#: The paper's MATLAB run times for 600 s of simulated time [s] (Table 2 of Zhang et al.).
PAPER_RUN_TIME_S = {"a": 11.75, "b": 57.91, "c": 43.62}
SCHEMES = ("a", "b", "c")
MB = 1024.0 * 1024.0


@dataclass(frozen=True)
class BenchOptions:
    """Size of a benchmark run (:meth:`quick` is a smoke test of every section)."""

    duration: float = 600.0
    """Simulated time of the scheme runs [s] (Section 4: 600 s)."""
    repeats: int = 3
    """Repeats of every timed run; the table reports medians."""
    reference_periods: int = 100
    """Controller periods replayed with the cvxpy reference (the whole fleet each)."""
    scaling_sizes: tuple[int, ...] = (4, 16, 64, 256)
    """Fleet sizes of the scaling runs (grid formation, collision avoidance on)."""
    scaling_duration: float = 60.0
    """Simulated time of each scaling run [s]."""
    cold_start: bool = True
    """Whether to time the first run in fresh processes."""
    empty_cache: bool = True
    """Whether the cold start is also timed with an empty numba cache (everything compiled,
    about a minute)."""
    quick: bool = False
    """Marks a smoke-test run in the result (the figures are then not representative)."""

    def __post_init__(self) -> None:
        for name in ("duration", "scaling_duration"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a time > 0 s, got {value!r}")
        for name in ("repeats", "reference_periods"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: expected an integer >= 1, got {value!r}")
        sizes = self.scaling_sizes
        if (
            not isinstance(sizes, tuple)
            or not sizes
            or any(isinstance(n, bool) or not isinstance(n, int) or n < 2 for n in sizes)
        ):
            raise ValueError(f"scaling_sizes: expected a tuple of integers >= 2, got {sizes!r}")

    @classmethod
    def quick_run(cls) -> BenchOptions:
        """Short runs of every section: checks that the suite works, in well under a minute."""
        return cls(
            duration=20.0,
            repeats=1,
            reference_periods=5,
            scaling_sizes=(4, 9),
            scaling_duration=5.0,
            cold_start=True,
            empty_cache=False,
            quick=True,
        )


# -- machine and memory --------------------------------------------------------------------
def machine_info() -> dict[str, Any]:
    """CPU, cores, memory, Python and the versions of the packages that set the speed."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    versions: dict[str, str | None] = {}
    for package in ("numpy", "numba", "llvmlite", "scipy", "daqp", "cvxpy", "clarabel"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {
        "cpu": cpu,
        "logical_cores": os.cpu_count(),
        "memory_gb": round(psutil.virtual_memory().total / 1024**3, 1),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "packages": versions,
    }


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages (other work on the machine)."""
    return [round(v, 2) for v in os.getloadavg()]


_STATUS = Path("/proc/self/status")
_CLEAR_REFS = Path("/proc/self/clear_refs")


def _status_kb(field: str) -> float | None:
    try:
        for line in _STATUS.read_text(encoding="ascii").splitlines():
            if line.startswith(field + ":"):
                return float(line.split()[1])
    except OSError:
        return None
    return None


@contextmanager
def peak_rss() -> Iterator[dict[str, float]]:
    """Measure the peak resident set size of this process over a block of code [MB].

    On Linux the kernel's high-water mark is reset on entry (``/proc/self/clear_refs``)
    and read on exit (``VmHWM``); elsewhere a thread samples the RSS every 5 ms. The dict
    yielded gets ``before_mb`` and, on exit, ``peak_mb``.
    """
    proc = psutil.Process()
    out = {"before_mb": proc.memory_info().rss / MB}
    exact = False
    try:
        _CLEAR_REFS.write_text("5", encoding="ascii")
        exact = _status_kb("VmHWM") is not None
    except OSError:
        exact = False
    stop = threading.Event()
    sampled = [out["before_mb"]]

    def sample() -> None:
        while not stop.wait(0.005):
            sampled.append(proc.memory_info().rss / MB)

    thread = None if exact else threading.Thread(target=sample, daemon=True)
    if thread is not None:
        thread.start()
    try:
        yield out
    finally:
        if thread is not None:
            stop.set()
            thread.join()
            out["peak_mb"] = max(max(sampled), proc.memory_info().rss / MB)
        else:
            out["peak_mb"] = (_status_kb("VmHWM") or 0.0) / 1024.0


# -- scenarios -----------------------------------------------------------------------------
def paper_scenario(scheme: str, duration: float) -> Scenario:
    """The built-in paper scenario with ``scheme`` and ``duration``."""
    return with_overrides(builtin_scenario("paper"), {"scheme": scheme, "duration": duration})


def grid_scenario(n_auv: int, duration: float, seed: int = 0) -> Scenario:
    """Scheme (a) on the paper scenario with ``n_auv`` vehicles in a grid (7.5 m spacing).

    The default ring graph of N, collision avoidance on, and initial poses at the slots
    (the helix of eq. (66) at t = 0 plus the offsets) moved by up to 1 m in x, y, z and
    0.2 rad in psi, drawn from ``seed``: the paper's sampling box cannot hold 256
    vehicles 4 m apart.
    """
    base = builtin_scenario("paper")
    spacing = base.formation.spacing
    offsets = formation_offsets("grid", n_auv, spacing, None)
    start = base.reference.reference().evaluate(np.zeros(1))[0][0]
    rng = np.random.default_rng(seed)
    jitter = np.zeros((n_auv, 5))
    jitter[:, :3] = rng.uniform(-1.0, 1.0, (n_auv, 3))
    jitter[:, 4] = rng.uniform(-0.2, 0.2, n_auv)
    eta = start[None, :] + offsets + jitter
    return with_overrides(
        base,
        {
            "name": f"bench-grid-{n_auv}",
            "scheme": "a",
            "duration": duration,
            "formation.kind": "grid",
            "formation.n_auv": n_auv,
            "initial.kind": "explicit",
            "initial.eta": eta.tolist(),
            "outer.collision.enabled": True,
        },
    )


# -- section 1: closed-loop runs -----------------------------------------------------------
def closed_loop_run(scenario: Scenario) -> dict[str, Any]:
    """One closed-loop run of ``scenario``: the closed loop's timings, solves, peak RSS."""
    setup = build_setup(scenario)
    gc.collect()
    with peak_rss() as memory:
        cpu = time.thread_time()
        logs = run_closed_loop(setup)
        cpu = time.thread_time() - cpu
    figures = _run_figures(scenario, logs)
    return figures | {
        # CPU time of this thread: what the run cost, whatever else the machine is doing
        "cpu_s": cpu,
        "real_time_factor_cpu": figures["simulated_s"] / cpu if cpu > 0 else math.nan,
        "rss_before_mb": memory["before_mb"],
        "peak_rss_mb": memory["peak_mb"],
    }


def _run_figures(scenario: Scenario, logs: ClosedLoopLogs) -> dict[str, Any]:
    n = scenario.formation.n_auv
    periods = logs.periods_done
    simulated = periods * scenario.controller_period
    qp_time = np.asarray(logs.arrays["qp_time"][:periods], dtype=float)
    solved = qp_time[np.isfinite(qp_time)]
    ca_rows = np.asarray(logs.arrays["n_ca_constraints"][:periods])
    wall = logs.wall_time
    plant_observer = logs.plant_time + logs.observer_time
    return {
        "complete": bool(logs.complete),
        "simulated_s": simulated,
        "wall_s": wall,
        "real_time_factor": simulated / wall if wall > 0 else math.nan,
        "controller_s": logs.controller_time,
        "plant_s": logs.plant_time,
        "observer_s": logs.observer_time,
        "plant_observer_s": plant_observer,
        "plant_observer_fraction": plant_observer / wall if wall > 0 else math.nan,
        "logging_s": logs.logging_time,
        "other_s": wall - logs.controller_time - plant_observer - logs.logging_time,
        "controller_per_vehicle_period_s": logs.controller_time / max(periods * n, 1),
        "solves": int(solved.size),
        "solve_median_s": float(np.median(solved)) if solved.size else math.nan,
        "solve_p99_s": float(np.percentile(solved, 99)) if solved.size else math.nan,
        "max_ca_rows": int(ca_rows.max()) if ca_rows.size else 0,
        "periods_with_ca_rows": int(np.count_nonzero(ca_rows.max(axis=1))) if ca_rows.size else 0,
    }


def _medians(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Median of every numeric field over repeats (booleans: all of them)."""
    out: dict[str, Any] = {}
    for key in rows[0]:
        values = [row[key] for row in rows]
        if isinstance(values[0], bool):
            out[key] = all(values)
        elif isinstance(values[0], int | float):
            out[key] = float(np.median(values))
        else:
            out[key] = values[0]
    return out


def scheme_section(options: BenchOptions, progress: Progress | None = None) -> dict[str, Any]:
    """Schemes (a), (b), (c) on the paper scenario, ``repeats`` times each, interleaved."""
    for scheme in SCHEMES:  # load the numba cache and warm the code paths of each scheme
        closed_loop_run(paper_scenario(scheme, min(options.duration, 5.0)))
    runs: dict[str, list[dict[str, Any]]] = {scheme: [] for scheme in SCHEMES}
    total = options.repeats * len(SCHEMES)
    done = 0
    for _ in range(options.repeats):
        for scheme in SCHEMES:  # interleaved, so that a change of load hits every scheme
            load = load_average()
            row = closed_loop_run(paper_scenario(scheme, options.duration))
            runs[scheme].append(row | {"load": load})
            done += 1
            if progress is not None:
                progress("schemes", done, total)
    out: dict[str, Any] = {}
    for scheme in SCHEMES:
        median = _medians([{k: v for k, v in r.items() if k != "load"} for r in runs[scheme]])
        out[scheme] = {
            "median": median,
            "repeats": runs[scheme],
            "paper_matlab_s": PAPER_RUN_TIME_S[scheme],
            "paper_matlab_s_scaled_to_duration": PAPER_RUN_TIME_S[scheme] * options.duration / 600,
        }
    a = out["a"]["median"]["controller_s"]
    out["ratios"] = {
        "controller_b_over_a": out["b"]["median"]["controller_s"] / a,
        "controller_c_over_a": out["c"]["median"]["controller_s"] / a,
        "wall_b_over_a": out["b"]["median"]["wall_s"] / out["a"]["median"]["wall_s"],
        "paper_b_over_a": PAPER_RUN_TIME_S["b"] / PAPER_RUN_TIME_S["a"],
        "paper_c_over_a": PAPER_RUN_TIME_S["c"] / PAPER_RUN_TIME_S["a"],
    }
    return out


# -- sections 2 and 3: replay against the reference, and the solver floor -------------------
class _Recorder:
    """Stands in for a controller: forwards everything and copies each solve's arguments."""

    def __init__(self, controller: object) -> None:
        self._controller = controller
        self.calls: list[tuple[tuple[Any, ...], dict[str, Any]]] = []

    def solve(self, *args: Any, **kwargs: Any) -> Any:
        self.calls.append((copy.deepcopy(args), copy.deepcopy(kwargs)))
        return self._controller.solve(*args, **kwargs)  # type: ignore[attr-defined]

    def __getattr__(self, name: str) -> Any:
        return getattr(self._controller, name)


def record_controller_inputs(
    scenario: Scenario, periods: int
) -> list[dict[str, list[tuple[tuple[Any, ...], dict[str, Any]]]]]:
    """Run ``periods`` periods of ``scenario`` and return every controller call, per vehicle.

    Each vehicle's entry maps ``'outer'``, ``'inner'`` (schemes a, b) or ``'single'``
    (scheme c) to the copied ``(args, kwargs)`` of every ``solve`` in period order.
    """
    short = with_overrides(scenario, {"duration": periods * scenario.controller_period})
    setup = build_setup(short)
    recorders: list[dict[str, _Recorder]] = []
    for agent in setup.agents:
        loops: dict[str, _Recorder] = {}
        for name in ("outer", "inner", "single"):
            controller = getattr(agent, name)
            if controller is not None:
                loops[name] = _Recorder(controller)
                setattr(agent, name, loops[name])
        recorders.append(loops)
    run_closed_loop(setup)
    return [{name: rec.calls for name, rec in loops.items()} for loops in recorders]


class WholeQpDaqp:
    """DAQP on the whole QP: not a :class:`~auvdmpc.mpc.qp.DaqpSolver`, so the controllers
    hand it the unsplit problem (how they solved it before the block split)."""

    name = "daqp-whole"

    def __init__(self, max_iterations: int = 1000, tolerance: float = 1e-9) -> None:
        self._solver = DaqpSolver(max_iterations, tolerance)
        self.seconds = 0.0
        self.calls = 0

    def solve(self, problem: QpProblem, warm_start: FloatArray | None = None) -> QpSolution:
        """:meth:`DaqpSolver.solve` of the whole problem, timed (:attr:`seconds`)."""
        start = time.perf_counter()
        try:
            return self._solver.solve(problem, warm_start)
        finally:
            self.seconds += time.perf_counter() - start
            self.calls += 1


class TimedDaqp(DaqpSolver):
    """DAQP that adds the wall time of every whole-QP ``solve`` call to :attr:`seconds`.

    A :class:`~auvdmpc.mpc.qp.DaqpSolver`, so the controllers keep their fast path; the
    blocks' time is counted by their :class:`~auvdmpc.mpc.blocks.BlockSolver`.
    """

    def __init__(self, max_iterations: int = 1000, tolerance: float = 1e-9) -> None:
        super().__init__(max_iterations, tolerance)
        self.seconds = 0.0
        self.calls = 0

    def solve(self, problem: QpProblem, warm_start: FloatArray | None = None) -> QpSolution:
        """:meth:`DaqpSolver.solve`, timed."""
        start = time.perf_counter()
        try:
            return super().solve(problem, warm_start)
        finally:
            self.seconds += time.perf_counter() - start
            self.calls += 1


def _controllers(
    scenario: Scenario, scheme: str, backend: str
) -> tuple[dict[str, Any], list[TimedDaqp | WholeQpDaqp]]:
    """Fresh controllers of one vehicle.

    ``backend`` is ``'fast'`` (DAQP on the blocks, timed), ``'blocks'`` (the same without
    the unconstrained check: every block goes to DAQP), ``'whole'`` (DAQP on the whole QP,
    :class:`WholeQpDaqp`) or ``'reference'`` (cvxpy).
    """
    loop_settings, inner_settings = controller_settings(scenario, scheme)
    nominal = scenario.vehicle.parameters()
    cfg = scenario.solver
    solvers: list[TimedDaqp | WholeQpDaqp] = []

    def solver() -> Any:
        if backend == "reference":
            return make_solver("cvxpy")
        timed = (
            WholeQpDaqp(cfg.max_iterations, cfg.tolerance)
            if backend == "whole"
            else TimedDaqp(cfg.max_iterations, cfg.tolerance)
        )
        solvers.append(timed)
        return timed

    loops: dict[str, Any]
    if scheme == "c":
        assert isinstance(loop_settings, SingleLoopSettings)
        loops = {"single": SingleLoop(loop_settings, nominal, solver())}
    else:
        assert isinstance(loop_settings, OuterLoopSettings)
        assert isinstance(inner_settings, InnerLoopSettings)
        loops = {
            "outer": OuterLoop(loop_settings, solver()),
            "inner": InnerLoop(inner_settings, nominal, solver()),
        }
    if backend == "blocks":
        for controller in loops.values():
            if getattr(controller, "blocks", None) is not None:
                controller.blocks.unconstrained_check = False
    return loops, solvers


def _command(result: Any) -> FloatArray:
    """The move a controller result applies (v(k) of the outer loop, else tau(k))."""
    return np.asarray(result.v_cmd if hasattr(result, "v_cmd") else result.tau, dtype=float)


def replay(
    scenario: Scenario,
    scheme: str,
    calls: Sequence[Mapping[str, Sequence[tuple[tuple[Any, ...], dict[str, Any]]]]],
    backend: str,
) -> dict[str, Any]:
    """Solve the recorded calls again with fresh controllers of ``backend``.

    Returns the fleet's controller time per period (wall and CPU time of this thread), the
    time per solve of each loop, the time inside the QP solver (fast backend: block-solver
    and whole-QP DAQP calls), the solver time the controllers report, and every applied
    move (for comparison).
    """
    periods = min(len(seq) for rec in calls for seq in rec.values())
    # Untimed first: loads whatever this backend has not run yet in this process (cvxpy's
    # import, a kernel's cache entry).
    for loops, _ in [_controllers(scenario, scheme, backend) for _ in calls[:1]]:
        for name, seq in calls[0].items():
            loops[name].solve(*seq[0][0], **seq[0][1])
    vehicles = [_controllers(scenario, scheme, backend) for _ in calls]
    per_period = np.zeros(periods)
    per_period_cpu = np.zeros(periods)
    per_solve: dict[str, list[float]] = {name: [] for name in calls[0]}
    reported = 0.0
    commands: dict[str, list[FloatArray]] = {name: [] for name in calls[0]}
    gc.collect()
    for k in range(periods):
        for (loops, _), rec in zip(vehicles, calls, strict=True):
            for name, seq in rec.items():
                args, kwargs = seq[k]
                cpu = time.thread_time()
                start = time.perf_counter()
                result = loops[name].solve(*args, **kwargs)
                elapsed = time.perf_counter() - start
                per_period_cpu[k] += time.thread_time() - cpu
                per_period[k] += elapsed
                per_solve[name].append(elapsed)
                reported += float(result.stats.solve_time)
                commands[name].append(_command(result))
    solver_time = 0.0
    block_calls = 0
    unconstrained = 0
    daqp_blocks = 0
    for loops, timed in vehicles:
        solver_time += sum(s.seconds for s in timed)
        for controller in loops.values():
            blocks = getattr(controller, "blocks", None)
            if blocks is not None:
                solver_time += blocks.wall_time
                block_calls += blocks.calls
                unconstrained += blocks.unconstrained_solves
                daqp_blocks += blocks.daqp_solves
    return {
        "periods": periods,
        "vehicles": len(calls),
        "period_s": per_period,
        "period_cpu_s": per_period_cpu,
        "per_solve_s": {name: np.asarray(v) for name, v in per_solve.items()},
        "controller_s": float(per_period.sum()),
        "solver_s": solver_time,
        "reported_solver_s": reported,
        "block_solves": block_calls,
        "blocks_unconstrained": unconstrained,
        "blocks_daqp": daqp_blocks,
        "commands": {name: np.asarray(v) for name, v in commands.items()},
    }


def _max_differences(a: Mapping[str, FloatArray], b: Mapping[str, FloatArray]) -> dict[str, float]:
    """Largest absolute difference of the applied moves, per loop."""
    return {name: float(np.max(np.abs(a[name] - b[name]))) for name in b}


def reference_section(
    options: BenchOptions, progress: Progress | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Sections 2 (fast path against cvxpy, same states) and 3 (the solver floor).

    Every scheme's controllers are replayed on the states of one recorded paper run three
    ways: the fast path, DAQP on the whole (unsplit) QP as before the block split, and the
    cvxpy reference. The moves of the fast path and of the whole QP must agree to the
    solver tolerance; cvxpy's interior point can be less accurate on the ill-conditioned
    inner QP (R = 1e-4; it then reports ``optimal_inaccurate`` with a higher objective).
    """
    reference: dict[str, Any] = {}
    floor: dict[str, Any] = {}
    for step, scheme in enumerate(SCHEMES):
        scenario = paper_scenario(scheme, options.duration)
        calls = record_controller_inputs(scenario, options.reference_periods)
        fast_runs: list[dict[str, Any]] = []
        whole_runs: list[dict[str, Any]] = []
        for _ in range(options.repeats):  # interleaved, as the schemes are
            fast_runs.append(replay(scenario, scheme, calls, "fast"))
            whole_runs.append(replay(scenario, scheme, calls, "whole"))
        ref = replay(scenario, scheme, calls, "reference")
        whole_period = float(np.median([np.median(r["period_s"]) for r in whole_runs]))
        fast_period = float(np.median([np.median(r["period_s"]) for r in fast_runs]))
        ref_period = float(np.median(ref["period_s"]))
        fast_cpu = float(np.median([np.median(r["period_cpu_s"]) for r in fast_runs]))
        ref_cpu = float(np.median(ref["period_cpu_s"]))
        differences = _max_differences(fast_runs[0]["commands"], ref["commands"])
        whole_differences = _max_differences(fast_runs[0]["commands"], whole_runs[0]["commands"])
        reference[scheme] = {
            "periods": ref["periods"],
            "vehicles": ref["vehicles"],
            "fast_period_s": fast_period,
            "reference_period_s": ref_period,
            "ratio": ref_period / fast_period,
            "fast_period_cpu_s": fast_cpu,
            "reference_period_cpu_s": ref_cpu,
            "ratio_cpu": ref_cpu / fast_cpu,
            "fast_solve_s": {
                name: float(np.median([np.median(r["per_solve_s"][name]) for r in fast_runs]))
                for name in ref["per_solve_s"]
            },
            "reference_solve_s": {
                name: float(np.median(v)) for name, v in ref["per_solve_s"].items()
            },
            "max_command_difference": differences,
            "whole_qp_period_s": whole_period,
            "whole_qp_over_fast": whole_period / fast_period,
            "max_command_difference_to_whole_qp": whole_differences,
            "load": load_average(),
        }
        solves = sum(len(v) for v in fast_runs[0]["per_solve_s"].values())
        controller = float(np.median([r["controller_s"] for r in fast_runs])) / solves
        solver = float(np.median([r["solver_s"] for r in fast_runs])) / solves
        reported = float(np.median([r["reported_solver_s"] for r in fast_runs])) / solves
        whole_solver = float(np.median([r["solver_s"] for r in whole_runs])) / solves
        blocks = fast_runs[0]["block_solves"]
        unconstrained = fast_runs[0]["blocks_unconstrained"]
        daqp_blocks = fast_runs[0]["blocks_daqp"]
        floor[scheme] = {
            "solves": solves,
            "controller_per_solve_s": controller,
            "solver_per_solve_s": solver,
            "controller_over_solver": controller / solver if solver > 0 else math.nan,
            "reported_solver_per_solve_s": reported,
            "controller_over_reported": controller / reported if reported > 0 else math.nan,
            "whole_qp_daqp_per_solve_s": whole_solver,
            "controller_over_whole_qp_daqp": controller / whole_solver,
            "block_solver_calls": blocks,
            "blocks_by_unconstrained_check": unconstrained,
            "blocks_by_daqp": daqp_blocks,
        }
        if progress is not None:
            progress("reference", step + 1, len(SCHEMES))
    return reference, floor


# -- section 4: scaling --------------------------------------------------------------------
def scaling_section(options: BenchOptions, progress: Progress | None = None) -> dict[str, Any]:
    """Grid fleets of every size in ``options.scaling_sizes``, ``repeats`` runs each."""
    closed_loop_run(grid_scenario(options.scaling_sizes[0], 2.0))  # warm the code paths
    rows: list[dict[str, Any]] = []
    for step, n in enumerate(options.scaling_sizes):
        load = load_average()
        runs = [
            closed_loop_run(grid_scenario(n, options.scaling_duration))
            for _ in range(options.repeats)
        ]
        rows.append({"n_auv": n, "load": load} | _medians(runs))
        if progress is not None:
            progress("scaling", step + 1, len(options.scaling_sizes))
    base = rows[0]["controller_per_vehicle_period_s"]
    for row in rows:
        row["growth"] = row["controller_per_vehicle_period_s"] / base
    return {"spacing_m": builtin_scenario("paper").formation.spacing, "rows": rows}


# -- section 6: cold start -----------------------------------------------------------------
_CHILD = """
import time
start = time.perf_counter()
import json, resource, sys
from auvdmpc.config import builtin_scenario, with_overrides
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import run_closed_loop
imported = time.perf_counter()
scenario = with_overrides(builtin_scenario("paper"), {"duration": float(sys.argv[1])})
setup = build_setup(scenario)
built = time.perf_counter()
logs = run_closed_loop(setup)
done = time.perf_counter()
print(json.dumps({
    "import_s": imported - start, "build_s": built - imported, "run_s": done - built,
    "in_process_s": done - start, "loop_wall_s": logs.wall_time, "complete": logs.complete,
    "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
}))
"""


def cold_start_run(duration: float, cache_dir: str | None = None) -> dict[str, Any]:
    """The paper run (scheme a) as the first thing a fresh Python process does.

    ``process_s`` is measured from spawning the interpreter to its exit; the child reports
    its imports, the build, the run (numba's cache loading or compilation included) and
    its peak RSS. With ``cache_dir`` numba uses that (empty) cache, so everything compiles.
    """
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, repr(float(duration))],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["no output"]
        raise RuntimeError(f"cold-start child failed ({proc.returncode}): {tail[0]}")
    return json.loads(proc.stdout.strip().splitlines()[-1]) | {"process_s": elapsed}


def cold_start_section(options: BenchOptions, progress: Progress | None = None) -> dict[str, Any]:
    """Fresh processes: with the numba cache on disk (repeated), and with an empty cache."""
    out: dict[str, Any] = {"duration_s": options.duration}
    cold_start_run(min(options.duration, 5.0))  # make sure the on-disk cache is complete
    warm = [cold_start_run(options.duration) for _ in range(options.repeats)]
    out["cached"] = _medians(warm) | {"load": load_average()}
    if progress is not None:
        progress("cold start", 1, 2 if options.empty_cache else 1)
    if options.empty_cache:
        with tempfile.TemporaryDirectory(prefix="auvdmpc-numba-") as cache:
            out["empty_cache"] = cold_start_run(options.duration, cache) | {"load": load_average()}
        if progress is not None:
            progress("cold start", 2, 2)
    return out


# -- all sections --------------------------------------------------------------------------
def targets(result: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The issue's targets against what was measured, one dict per target."""
    schemes = result["schemes"]
    a = schemes["a"]["median"]
    b_over_a = schemes["ratios"]["controller_b_over_a"]
    share = 100 * a["plant_observer_fraction"]
    rows: list[tuple[str, str, float, bool]] = [
        ("real-time factor, scheme (a), paper", ">= 1000", a["real_time_factor"],
         a["real_time_factor"] >= 1000),
        ("plant + observers, % of the closed loop, (a)", "< 10", share, share < 10),
        ("peak RSS, paper scenario, (a) [MB]", "< 250", a["peak_rss_mb"], a["peak_rss_mb"] < 250),
        ("controller time (b) / (a) (paper: 4.9)", ">= 3", b_over_a, b_over_a >= 3),
    ]  # fmt: skip
    ref = result.get("reference", {}).get("a")
    if ref is not None:
        rows.append(
            ("cvxpy / fast path, per period, (a)", ">= 30", ref["ratio"], ref["ratio"] >= 30)
        )
    floor = result.get("floor", {}).get("a")
    if floor is not None:
        value = floor["controller_over_solver"]
        rows.append(("controller / time in the QP solver, (a)", "<= 3", value, value <= 3))
    scaling = result.get("scaling")
    if scaling is not None:
        first, last = scaling["rows"][0], scaling["rows"][-1]
        rows.append(
            (
                f"controller per vehicle, N = {last['n_auv']} / N = {first['n_auv']}",
                "<= 1.5",
                last["growth"],
                last["growth"] <= 1.5,
            )
        )
        peak = last["peak_rss_mb"]
        rows.append((f"peak RSS, N = {last['n_auv']} [MB]", "< 2048", peak, peak < 2048))
    cold = result.get("cold_start", {}).get("cached")
    if cold is not None:
        seconds = cold["process_s"]
        rows.append(("cold start, cached kernels [s]", "< 5", seconds, seconds < 5))
    return [
        {"name": name, "target": target, "measured": float(value), "met": bool(met)}
        for name, target, value, met in rows
    ]


def run_bench(
    options: BenchOptions | None = None, progress: Progress | None = None
) -> dict[str, Any]:
    """Run every section and return the result (JSON-ready once :func:`write_bench` cleans it).

    Parameters
    ----------
    options
        Sizes (default: the full benchmark; :meth:`BenchOptions.quick_run` for a smoke test).
    progress
        Called as ``progress(section, done, total)``.
    """
    opts = BenchOptions() if options is None else options
    started = time.perf_counter()
    result: dict[str, Any] = {
        "schema": BENCH_SCHEMA,
        "options": asdict(opts),
        "machine": machine_info(),
        "load_start": load_average(),
    }
    # Cold starts first: they spawn processes, and the rest of the suite then runs in a
    # process whose caches are all loaded.
    if opts.cold_start:
        result["cold_start"] = cold_start_section(opts, progress)
    result["schemes"] = scheme_section(opts, progress)
    result["scaling"] = scaling_section(opts, progress)
    result["reference"], result["floor"] = reference_section(opts, progress)
    result["targets"] = targets(result)
    result["load_end"] = load_average()
    result["bench_wall_s"] = time.perf_counter() - started
    return result


def write_bench(result: Mapping[str, Any], path: str | Path) -> Path:
    """Write the result as JSON (atomically; NaN becomes null), creating the directory."""
    # imported here: results brings in xarray, which the timed runs do not need (peak RSS)
    from auvdmpc.results import write_json

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    return write_json(out, result)


# -- the table -----------------------------------------------------------------------------
def _us(seconds: float) -> str:
    return f"{seconds * 1e6:.1f}"


def format_table(result: Mapping[str, Any]) -> str:
    """The benchmark as one plain-text table (sections one after the other)."""
    lines: list[str] = []
    schemes = result["schemes"]
    duration = result["options"]["duration"]
    lines.append(
        f"closed loop, paper scenario, {duration:g} s simulated, median of "
        f"{result['options']['repeats']} (load at start {result['load_start']})"
    )
    header = (
        f"{'scheme':>6} {'wall s':>7} {'RTF':>6} {'RTF cpu':>7} {'ctrl s':>7} "
        f"{'plant+obs s':>11} {'log s':>6} {'solves':>7} {'solve med us':>12} {'p99 us':>7} "
        f"{'peak MB':>8} {'MATLAB s':>8}"
    )
    lines += [header, "-" * len(header)]
    for scheme in SCHEMES:
        m = schemes[scheme]["median"]
        lines.append(
            f"{scheme:>6} {m['wall_s']:7.3f} {m['real_time_factor']:6.0f} "
            f"{m['real_time_factor_cpu']:7.0f} "
            f"{m['controller_s']:7.3f} {m['plant_observer_s']:11.3f} {m['logging_s']:6.3f} "
            f"{m['solves']:7.0f} {_us(m['solve_median_s']):>12} {_us(m['solve_p99_s']):>7} "
            f"{m['peak_rss_mb']:8.0f} {schemes[scheme]['paper_matlab_s_scaled_to_duration']:8.2f}"
        )
    r = schemes["ratios"]
    lines.append(
        f"controller time (b)/(a) = {r['controller_b_over_a']:.2f}, (c)/(a) = "
        f"{r['controller_c_over_a']:.2f} (paper: {r['paper_b_over_a']:.2f}, "
        f"{r['paper_c_over_a']:.2f})"
    )
    if "reference" in result:
        lines.append("")
        lines.append(
            "same controllers, same recorded states: fast path, DAQP on the whole QP, cvxpy"
        )
        header = (
            f"{'scheme':>6} {'periods':>7} {'fast us/period':>14} {'whole us':>9} "
            f"{'cvxpy us/period':>15} {'cvxpy/fast':>10} {'(cpu)':>6} {'|d| whole':>9} "
            f"{'|d| cvxpy':>9}"
        )
        lines += [header, "-" * len(header)]
        for scheme in SCHEMES:
            ref = result["reference"][scheme]
            diff = max(ref["max_command_difference"].values())
            whole = max(ref["max_command_difference_to_whole_qp"].values())
            lines.append(
                f"{scheme:>6} {ref['periods']:7d} {_us(ref['fast_period_s']):>14} "
                f"{_us(ref['whole_qp_period_s']):>9} {_us(ref['reference_period_s']):>15} "
                f"{ref['ratio']:10.0f} {ref['ratio_cpu']:6.0f} {whole:9.1e} {diff:9.1e}"
            )
    if "floor" in result:
        lines.append("")
        lines.append("the floor: controller time per solve against the time inside the QP solver")
        header = (
            f"{'scheme':>6} {'ctrl us':>8} {'solver us':>9} {'ctrl/solver':>11} "
            f"{'reported us':>11} {'ctrl/reported':>13} {'DAQP whole us':>13} "
            f"{'ctrl/whole':>10} {'check/DAQP blocks':>17}"
        )
        lines += [header, "-" * len(header)]
        for scheme in SCHEMES:
            f = result["floor"][scheme]
            lines.append(
                f"{scheme:>6} {_us(f['controller_per_solve_s']):>8} "
                f"{_us(f['solver_per_solve_s']):>9} {f['controller_over_solver']:11.2f} "
                f"{_us(f['reported_solver_per_solve_s']):>11} "
                f"{f['controller_over_reported']:13.1f} "
                f"{_us(f['whole_qp_daqp_per_solve_s']):>13} "
                f"{f['controller_over_whole_qp_daqp']:10.2f} "
                f"{f['blocks_by_unconstrained_check']:>8d}/{f['blocks_by_daqp']:<8d}"
            )
    if "scaling" in result:
        lines.append("")
        lines.append(
            f"scaling: grid formation, collision avoidance on, "
            f"{result['options']['scaling_duration']:g} s simulated"
        )
        header = (
            f"{'N':>5} {'ctrl us/veh/period':>18} {'growth':>7} {'wall s':>7} {'RTF':>7} "
            f"{'RTF cpu':>7} {'peak MB':>8} {'max CA rows':>11}"
        )
        lines += [header, "-" * len(header)]
        for row in result["scaling"]["rows"]:
            lines.append(
                f"{row['n_auv']:5d} {_us(row['controller_per_vehicle_period_s']):>18} "
                f"{row['growth']:7.2f} {row['wall_s']:7.3f} {row['real_time_factor']:7.0f} "
                f"{row['real_time_factor_cpu']:7.0f} {row['peak_rss_mb']:8.0f} "
                f"{row['max_ca_rows']:11.0f}"
            )
    if "cold_start" in result:
        lines.append("")
        cold = result["cold_start"]
        lines.append(f"cold start: first paper run ({cold['duration_s']:g} s) in a fresh process")
        header = (
            f"{'cache':>12} {'process s':>9} {'import s':>8} {'build s':>7} {'run s':>6} "
            f"{'peak MB':>8}"
        )
        lines += [header, "-" * len(header)]
        for name in ("cached", "empty_cache"):
            if name in cold:
                c = cold[name]
                lines.append(
                    f"{name:>12} {c['process_s']:9.2f} {c['import_s']:8.2f} {c['build_s']:7.2f} "
                    f"{c['run_s']:6.2f} {c['peak_rss_mb']:8.0f}"
                )
    lines.append("")
    lines.append("targets")
    for t in result.get("targets", []):
        met = "met" if t["met"] else "NOT met"
        lines.append(f"  {t['name']:52s} {t['target']:>7} {t['measured']:>9.3g}  {met}")
    return "\n".join(lines)
