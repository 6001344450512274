"""Controller time per solve versus time inside DAQP and versus the cvxpy reference.

Runs each controller (outer and inner loop, standard and Laguerre, paper sizes) over a
short closed-loop sequence of realistic states and reports medians per call of

* ``controller``: the whole ``solve()`` (matrix building, QP assembly, solver, bookkeeping);
* ``daqp wall``: the time inside the DAQP calls (``update`` + ``solve``; the update
  refactors H, which changes every period);
* ``daqp solve``: DAQP's own ``info['solve_time']`` (the active-set iterations only);
* ``cvxpy``: the same QP through :class:`auvdmpc.mpc.qp.CvxpyReference`.

Usage: ``python benchmarks/qp_bench.py [--steps 300]``. Numbers depend on the machine load.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from auvdmpc.mpc import (
    CvxpyReference,
    DaqpSolver,
    InnerLoop,
    InnerLoopSettings,
    LaguerreSettings,
    OuterLoop,
    OuterLoopSettings,
    QpProblem,
    QpSolution,
)
from auvdmpc.mpc.inner_loop import velocity_model
from auvdmpc.vehicle import kinematics_matrix, torpedo
from auvdmpc.vehicle.model import FORM_OMEGA


class TimedDaqp:
    """DAQP with the wall time of each call recorded."""

    name = "daqp-timed"

    def __init__(self) -> None:
        self.inner = DaqpSolver()
        self.wall: list[float] = []
        self.solve_time: list[float] = []

    def solve(self, problem: QpProblem, warm_start: np.ndarray | None = None) -> QpSolution:
        start = time.perf_counter()
        out = self.inner.solve(problem, warm_start)
        self.wall.append(time.perf_counter() - start)
        self.solve_time.append(out.solve_time)
        return out


def helix(t: np.ndarray) -> np.ndarray:
    """Reference (66) with tangent attitudes (PAPER_NOTES "Reference and formation")."""
    w = 0.005 * np.pi
    return np.column_stack(
        [
            30 * np.cos(w * t),
            30 * np.sin(w * t),
            -0.05 * t - 3,
            np.full(t.size, np.arctan2(0.05, 30 * w)),
            w * t + np.pi / 2,
        ]
    )


def bench_outer(laguerre: LaguerreSettings | None, steps: int) -> dict[str, float]:
    s = OuterLoopSettings(laguerre=laguerre)
    solver = TimedDaqp()
    ctrl = OuterLoop(s, solver)
    eta = np.array([35.0, 10.0, -5.0, 0.0, 1.5])
    v = np.zeros(5)
    other = np.array([20.0, 25.0, -4.0])
    wall, problems = [], []
    for k in range(steps):
        t = (k + np.arange(1, s.Np + 1)) * s.Ts
        y_f = helix(t) + np.array([0, 0, 6.5, 0, 0])
        neighbour = (helix(t) + np.array([0, -7.5, 0, 0, 0]), np.array([0, 7.5, 6.5, 0, 0]), 1.0)
        others = [np.tile(other, (s.Np, 1))]
        start = time.perf_counter()
        result = ctrl.solve(eta, v, y_f, [neighbour], others)
        wall.append(time.perf_counter() - start)
        if k % max(steps // 20, 1) == 0 and ctrl.last_problem is not None:
            problems.append(ctrl.last_problem)
        v = result.v_cmd
        eta = eta + s.Ts * kinematics_matrix(eta) @ v
    return _summary(wall, solver, problems)


def bench_inner(laguerre: LaguerreSettings | None, steps: int) -> dict[str, float]:
    s = InnerLoopSettings(laguerre=laguerre)
    params = torpedo()
    solver = TimedDaqp()
    ctrl = InnerLoop(s, params, solver)
    nu = np.zeros(5)
    tau = np.zeros(5)
    A, D = np.empty((10, 10)), np.empty(10)
    wall, problems = [], []
    for k in range(steps):
        t = (k + np.arange(1, s.Np + 1)) * s.Ts
        v_ref = np.column_stack(
            [1.0 + 0.3 * np.sin(0.05 * t), 0.1 * np.sin(0.1 * t), 0.05 + 0 * t, 0 * t, 0.05 + 0 * t]
        )
        tau_d_hat = np.array([5.0, -2.0, 3.0, 0.1, 0.2])
        start = time.perf_counter()
        result = ctrl.solve(nu, tau, tau_d_hat, v_ref)
        wall.append(time.perf_counter() - start)
        if k % max(steps // 20, 1) == 0 and ctrl.last_problem is not None:
            problems.append(ctrl.last_problem)
        tau = result.tau
        velocity_model(params.packed(), nu, tau_d_hat, s.Ts, FORM_OMEGA, A, D)
        nu = A[:5, :5] @ nu + A[:5, 5:] @ tau + D[:5]
    return _summary(wall, solver, problems)


def _summary(wall: list[float], solver: TimedDaqp, problems: list[QpProblem]) -> dict[str, float]:
    reference = CvxpyReference()
    cvx = []
    for problem in problems:
        start = time.perf_counter()
        reference.solve(problem)
        cvx.append(time.perf_counter() - start)
    skip = 5  # first periods: numba dispatch warm-up and DAQP setup
    return {
        "controller": float(np.median(wall[skip:])) * 1e6,
        "daqp_wall": float(np.median(solver.wall[skip:])) * 1e6,
        "daqp_solve": float(np.median(solver.solve_time[skip:])) * 1e6,
        "cvxpy": float(np.median(cvx)) * 1e6,
    }


def main() -> None:
    """Print the table of medians (microseconds per call)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    steps = parser.parse_args().steps
    rows = [
        ("outer standard (Np 20, Nc 8)", bench_outer(None, steps)),
        ("outer Laguerre (a 0.7, M 3)", bench_outer(LaguerreSettings(), steps)),
        ("inner standard (Np 10, Nc 5)", bench_inner(None, steps)),
        ("inner Laguerre (a 0.7, M 3)", bench_inner(LaguerreSettings(), steps)),
    ]
    header = (
        f"{'controller':32s} {'solve()':>9s} {'daqp wall':>10s} {'daqp info':>10s} {'cvxpy':>9s}"
    )
    print(header)
    for name, r in rows:
        print(
            f"{name:32s} {r['controller']:9.1f} {r['daqp_wall']:10.1f} {r['daqp_solve']:10.1f} "
            f"{r['cvxpy']:9.0f}"
        )
    print("medians in microseconds per call")


if __name__ == "__main__":
    main()
