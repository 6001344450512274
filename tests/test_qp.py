"""QP container, backends and the soft-row assembly."""

from __future__ import annotations

import daqp
import numpy as np
import pytest

from auvdmpc.mpc.qp import (
    RELAXED_PRIMAL_TOLERANCE,
    RELAXED_STATUS,
    CvxpyReference,
    DaqpSolver,
    QpProblem,
    QpsolversSolver,
    daqp_status,
    make_solver,
    quadratic_cost,
)
from auvdmpc.mpc.soft import SoftRows, grouped_rows, soft_problem, with_worst_slack

RNG = np.random.default_rng(7)


def _random_problem(n: int = 12, m: int = 10, seed: int = 0) -> QpProblem:
    rng = np.random.default_rng(seed)
    G = rng.standard_normal((2 * n, n))
    H = G.T @ G + 0.1 * np.eye(n)
    f = 5 * rng.standard_normal(n)
    lb = -rng.uniform(0.2, 1.0, n)
    ub = rng.uniform(0.2, 1.0, n)
    lb[0], ub[1] = -np.inf, np.inf
    A = rng.standard_normal((m, n))
    bl = -rng.uniform(0.1, 1.0, m)
    bu = rng.uniform(0.1, 1.0, m)
    bl[2], bu[3] = -np.inf, np.inf
    return QpProblem(H, f, lb, ub, A, bl, bu)


def _feasibility(problem: QpProblem, x: np.ndarray) -> float:
    rows = problem.A @ x
    return float(
        max(
            np.max(problem.lb - x),
            np.max(x - problem.ub),
            np.max(problem.bl - rows, initial=-np.inf),
            np.max(rows - problem.bu, initial=-np.inf),
        )
    )


@pytest.mark.parametrize("seed", range(4))
def test_daqp_matches_cvxpy_reference(seed: int) -> None:
    problem = _random_problem(seed=seed)
    daqp_sol = DaqpSolver().solve(problem)
    ref = CvxpyReference().solve(problem)
    assert daqp_sol.success and ref.success
    assert daqp_sol.x is not None and ref.x is not None
    np.testing.assert_allclose(daqp_sol.x, ref.x, atol=1e-6)
    assert _feasibility(problem, daqp_sol.x) < 1e-9
    assert daqp_sol.active_set_size > 0  # the random bounds are tight enough to bind


def test_qpsolvers_backend_agrees() -> None:
    problem = _random_problem(seed=11)
    a = QpsolversSolver("clarabel").solve(problem)
    b = DaqpSolver().solve(problem)
    assert a.success and a.x is not None and b.x is not None
    np.testing.assert_allclose(a.x, b.x, atol=1e-6)


def test_daqp_reuses_the_model_until_the_size_changes() -> None:
    solver = DaqpSolver()
    p1 = _random_problem(seed=1)
    s1 = solver.solve(p1)
    again = solver.solve(p1)
    assert solver.setups == 1
    assert again.iterations <= 1  # warm start: the previous working set is optimal
    np.testing.assert_allclose(again.x, s1.x, atol=1e-12)  # type: ignore[arg-type]
    solver.solve(_random_problem(m=7, seed=2))
    assert solver.setups == 2


def test_infeasible_problem_is_reported_not_raised() -> None:
    H = np.eye(2)
    A = np.array([[1.0, 0.0], [1.0, 0.0]])
    problem = QpProblem(
        H,
        np.zeros(2),
        -np.ones(2),
        np.ones(2),
        A,
        np.array([0.5, -np.inf]),
        np.array([np.inf, 0.0]),
    )
    for solver in (DaqpSolver(), CvxpyReference()):
        result = solver.solve(problem)
        assert not result.success
        assert result.x is None


def test_solver_exception_is_reported_not_raised() -> None:
    bad = QpProblem(
        np.full((2, 2), np.nan),
        np.zeros(2),
        -np.ones(2),
        np.ones(2),
        np.zeros((0, 2)),
        np.zeros(0),
        np.zeros(0),
    )
    result = DaqpSolver().solve(bad)
    assert not result.success


def test_soft_rows_are_exact_when_feasible_and_relaxed_when_not() -> None:
    base = _random_problem(seed=5)
    n = base.n_variables
    # A feasible soft block: the exact penalty reproduces the hard solution with s = 0.
    row = RNG.standard_normal((3, n))
    hard = QpProblem(base.H, base.f, base.lb, base.ub, np.vstack([base.A, row]),
                     np.concatenate([base.bl, [-0.3, -0.3, -0.3]]),
                     np.concatenate([base.bu, [np.inf] * 3]))  # fmt: skip
    soft, index = soft_problem(
        base.H, base.f, base.lb, base.ub, base.A, base.bl, base.bu,
        (SoftRows(row, np.full(3, -0.3), 1e7, 1.0),),
    )  # fmt: skip
    assert index == (n,)
    x_soft = DaqpSolver().solve(soft).x
    x_hard = CvxpyReference().solve(hard).x
    assert x_soft is not None and x_hard is not None
    assert abs(x_soft[n]) < 1e-9
    np.testing.assert_allclose(x_soft[:n], x_hard, atol=1e-6)
    # An impossible soft row (needs 100 beyond the box) is relaxed by exactly the gap.
    big = np.zeros((1, n))
    big[0, 2] = 1.0
    soft2, _ = soft_problem(
        base.H, base.f, base.lb, base.ub, base.A, base.bl, base.bu,
        (SoftRows(big, np.array([base.ub[2] + 100.0]), 1e7, 1.0),),
    )  # fmt: skip
    x2 = DaqpSolver().solve(soft2).x
    assert x2 is not None
    assert x2[n] == pytest.approx(100.0, abs=1e-6)


def test_a_slack_per_block_keeps_the_rows_that_can_hold() -> None:
    """min |z|^2 in the box |z| <= 1 with the soft rows z0 >= 100 (beyond the box: a
    neighbour's sphere the vehicle cannot leave) and z1 >= 0.5. Sharing one slack s, the
    first row sets s = 99 and the second row costs nothing while 0.5 - z1 <= 99: z1 = 0,
    the row that could hold is dropped. A slack per block (the robust rows' one per
    neighbour, grouped_rows) keeps it: z1 = 0.5, its slack 0, the other's 99."""
    H, f = np.eye(2), np.zeros(2)
    lb, ub = -np.ones(2), np.ones(2)
    A, bl, bu = np.zeros((0, 2)), np.zeros(0), np.zeros(0)
    rows, lower = np.eye(2), np.array([100.0, 0.5])
    shared, _ = soft_problem(H, f, lb, ub, A, bl, bu, (SoftRows(rows, lower, 10.0, 1e-6),))
    x = DaqpSolver().solve(shared).x
    assert x is not None
    np.testing.assert_allclose(x, [1.0, 0.0, 99.0], atol=1e-6)
    blocks = grouped_rows(rows, lower, np.array([0, 1]), 10.0, 1e-6)
    assert len(blocks) == 2
    apart, index = soft_problem(H, f, lb, ub, A, bl, bu, blocks)
    assert index == (2, 3)
    x = DaqpSolver().solve(apart).x
    assert x is not None
    np.testing.assert_allclose(x, [1.0, 0.5, 99.0, 0.0], atol=1e-6)


def test_the_shared_slack_keeps_the_largest_violation_least() -> None:
    """Two neighbours on either side, z0 >= 1 and -z0 >= 1 (both cannot hold), and a
    tracking term pulling z0 to 5. With a slack per neighbour only, every z0 in [-1, 1]
    costs the same violation, 2: the tracking term picks z0 = 1 and gives the second
    neighbour up (violation 2, the first 0). With the shared slack as well
    (with_worst_slack), the largest violation is charged too: z0 = 0, each violated by 1;
    the rows that can hold still do (z1 >= 0.5, its slack 0)."""
    H, f = 1e-3 * np.eye(2), np.array([-5e-3, 0.0])
    lb, ub = -10 * np.ones(2), 10 * np.ones(2)
    A, bl, bu = np.zeros((0, 2)), np.zeros(0), np.zeros(0)
    rows = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]])
    lower, group = np.array([1.0, 1.0, 0.5]), np.array([0, 1, 2])
    each, _ = soft_problem(H, f, lb, ub, A, bl, bu, grouped_rows(rows, lower, group, 10.0, 1e-6))
    x = DaqpSolver().solve(each).x
    assert x is not None
    np.testing.assert_allclose(x[:2], [1.0, 0.5], atol=1e-6)
    np.testing.assert_allclose(x[2:], [0.0, 2.0, 0.0], atol=1e-6)
    both = with_worst_slack(rows, lower, group)
    np.testing.assert_array_equal(both[2], [0, 1, 2, 3, 3, 3])
    worst, index = soft_problem(H, f, lb, ub, A, bl, bu, grouped_rows(*both, 10.0, 1e-6))
    assert index == (2, 3, 4, 5)
    x = DaqpSolver().solve(worst).x
    assert x is not None
    np.testing.assert_allclose(x[:2], [0.0, 0.5], atol=1e-6)
    np.testing.assert_allclose(x[2:], [1.0, 1.0, 0.0, 1.0], atol=1e-6)


def test_grouped_rows_split_at_every_new_slack() -> None:
    A, lower = np.arange(10.0).reshape(5, 2), np.arange(5.0)
    blocks = grouped_rows(A, lower, np.array([0, 0, 1, 2, 2]), 3.0, 0.5)
    assert [b.A.shape[0] for b in blocks] == [2, 1, 2]
    np.testing.assert_array_equal(np.concatenate([b.lower for b in blocks]), lower)
    assert all(b.penalty == 3.0 and b.weight == 0.5 for b in blocks)


def test_empty_soft_blocks_add_no_variable() -> None:
    base = _random_problem(seed=6)
    empty = SoftRows(np.zeros((0, base.n_variables)), np.zeros(0), 1.0, 1.0)
    problem, index = soft_problem(
        base.H, base.f, base.lb, base.ub, base.A, base.bl, base.bu, (empty,)
    )
    assert index == (-1,)
    assert problem.n_variables == base.n_variables


def test_quadratic_cost_matches_formula() -> None:
    G = RNG.standard_normal((30, 8))
    w = RNG.uniform(0.5, 2, 30)
    e = RNG.standard_normal(30)
    R = np.diag(RNG.uniform(0.1, 1, 8))
    H, f = quadratic_cost(G, w, e, R)
    np.testing.assert_allclose(H, G.T @ np.diag(w) @ G + R, atol=1e-12)
    np.testing.assert_allclose(f, G.T @ (w * e), atol=1e-12)


def test_problem_shapes_are_checked() -> None:
    with pytest.raises(ValueError, match="QpProblem"):
        QpProblem(
            np.eye(3),
            np.zeros(2),
            np.zeros(2),
            np.zeros(2),
            np.zeros((0, 2)),
            np.zeros(0),
            np.zeros(0),
        )


def test_make_solver() -> None:
    assert isinstance(make_solver("daqp"), DaqpSolver)
    assert isinstance(make_solver("cvxpy"), CvxpyReference)
    assert make_solver("qpsolvers:osqp").name == "qpsolvers:osqp"
    with pytest.raises(ValueError, match="backend"):
        make_solver("gurobi")
    with pytest.raises(ValueError, match="solver"):
        make_solver("qpsolvers:nonexistent")
    with pytest.raises(ValueError, match="max_iterations"):
        make_solver("daqp", max_iterations=0)


_DAQP_MODEL = daqp.Model


class _StopsAtTightTolerance:
    """A ``daqp.Model`` that stops with ``flag`` at any ``primal_tol`` below DAQP's own
    1e-6, as DAQP does on some of scheme (c)'s degenerate QPs at 1e-9 (cycling, or the
    undocumented flag 4), and is the real model otherwise."""

    flag = -2

    def __init__(self) -> None:
        self._real = _DAQP_MODEL()
        self.settings: dict[str, float] = {}

    def setup(self, *args: object, **kwargs: object) -> tuple[int, float]:
        self._real.settings = self.settings
        return self._real.setup(*args, **kwargs)

    def update(self, **kwargs: object) -> int:
        return self._real.update(**kwargs)

    def solve(self) -> tuple[np.ndarray, float, int, dict]:
        x, fval, flag, info = self._real.solve()
        if self.settings["primal_tol"] < RELAXED_PRIMAL_TOLERANCE:
            return x, fval, self.flag, info
        return x, fval, flag, info


@pytest.mark.parametrize("flag", [-2, -4, 4])
def test_a_stopped_solve_is_answered_at_the_relaxed_tolerance(
    monkeypatch: pytest.MonkeyPatch, flag: int
) -> None:
    problem = _random_problem(seed=3)
    expected = DaqpSolver().solve(problem)
    monkeypatch.setattr(_StopsAtTightTolerance, "flag", flag)
    monkeypatch.setattr(daqp, "Model", _StopsAtTightTolerance)
    solver = DaqpSolver(tolerance=1e-9)
    result = solver.solve(problem)
    assert result.success and result.status == RELAXED_STATUS
    assert result.x is not None and expected.x is not None
    np.testing.assert_allclose(result.x, expected.x, atol=1e-6)
    assert _feasibility(problem, result.x) < RELAXED_PRIMAL_TOLERANCE
    assert solver.relaxed_solves == 1
    # the relaxed model is not kept: the next solve sets up again at 1e-9
    setups = solver.setups
    assert solver.solve(problem).status == RELAXED_STATUS and solver.setups == setups + 2


@pytest.mark.parametrize(("flag", "tolerance"), [(-1, 1e-9), (-3, 1e-9), (-2, 1e-6)])
def test_no_second_solve_for_a_verdict_on_the_problem_or_at_daqps_tolerance(
    monkeypatch: pytest.MonkeyPatch, flag: int, tolerance: float
) -> None:
    """Infeasible and unbounded are properties of the problem, and at DAQP's own
    tolerance there is nothing to relax: those stops are failures (the loops fall back)."""
    monkeypatch.setattr(_StopsAtTightTolerance, "flag", flag)
    monkeypatch.setattr(_StopsAtTightTolerance, "solve", _always_stops)
    monkeypatch.setattr(daqp, "Model", _StopsAtTightTolerance)
    solver = DaqpSolver(tolerance=tolerance)
    result = solver.solve(_random_problem(seed=3))
    assert not result.success and result.status == daqp_status(flag)
    assert solver.relaxed_solves == 0


def _always_stops(self: _StopsAtTightTolerance) -> tuple[np.ndarray, float, int, dict]:
    x, fval, _, info = self._real.solve()
    return x, fval, self.flag, info
