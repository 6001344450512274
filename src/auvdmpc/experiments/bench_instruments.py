"""Instrumentation of ``auvdmpc bench``: machine, memory, one timed run, recorded controller calls.

:func:`closed_loop_run` times one closed loop and splits it into the loop's own buckets;
:func:`record_controller_inputs` and :func:`replay` solve the same controller calls again with
another backend (the fast path, DAQP on the whole QP, the cvxpy reference), timing every
solve; :class:`TimedDaqp` and :class:`WholeQpDaqp` count the time spent inside DAQP.
The harness that combines them into sections is :mod:`auvdmpc.experiments.bench`.
"""

from __future__ import annotations

import copy
import gc
import math
import os
import platform
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import psutil
from numpy.typing import NDArray

from auvdmpc.config import Scenario, with_overrides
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
MB = 1024.0 * 1024.0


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


# -- one closed-loop run ------------------------------------------------------------------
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


# -- replay of recorded controller calls (sections reference and floor) -------------------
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
