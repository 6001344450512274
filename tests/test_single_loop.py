"""Scheme (c) single-loop DMPC: model, closed form, cvxpy, bounds, soft limits, fallback."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from auvdmpc.mpc.inner_loop import velocity_model
from auvdmpc.mpc.prediction import single_loop_prediction
from auvdmpc.mpc.qp import CvxpyReference, DaqpSolver, QpProblem, QpSolution
from auvdmpc.mpc.settings import (
    CollisionSettings,
    InnerLoopSettings,
    LaguerreSettings,
    OuterLoopSettings,
    SingleLoopSettings,
)
from auvdmpc.mpc.single_loop import SingleLoop
from auvdmpc.vehicle import kinematics_matrix, torpedo
from auvdmpc.vehicle.model import FORM_OMEGA

PARAMS = torpedo()
NO_CA = CollisionSettings(enabled=False)


def helix(t: np.ndarray) -> np.ndarray:
    w = 0.005 * np.pi
    return np.column_stack(
        [
            30 * np.cos(w * t),
            30 * np.sin(w * t),
            -0.05 * t - 3,
            np.full(t.size, 0.0106),
            w * t + np.pi / 2,
        ]
    )


def random_state(rng: np.random.Generator, s: SingleLoopSettings) -> dict[str, object]:
    t = rng.uniform(0, 600) + s.Ts * np.arange(1, s.Np + 1)
    y_f = helix(t)
    eta = y_f[0] + rng.normal(0, 2, 5) * [1, 1, 1, 0.05, 0.2]
    return {
        "eta": eta,
        "nu": rng.uniform(-1, 1, 5) * [1.0, 0.3, 0.3, 0.03, 0.1],
        "tau_prev": rng.uniform(np.array(s.tau_min), np.array(s.tau_max)) * 0.3,
        "y_f": y_f,
        "neighbours": [(y_f + rng.normal(0, 1, 5) * [1, 1, 1, 0, 0], np.zeros(5), 1.0)],
    }


def test_from_loops_takes_the_right_fields() -> None:
    outer = OuterLoopSettings(Np=12, Nc=4, Q_f=(1, 2, 3, 4, 5))
    inner = InnerLoopSettings(R=(0.5,) * 5, tau_max=(100, 100, 100, 5, 5))
    single = SingleLoopSettings.from_loops(outer, inner)
    assert (single.Np, single.Nc, single.Q_f, single.R) == (12, 4, outer.Q_f, inner.R)
    assert single.tau_max == inner.tau_max and single.u_max == outer.u_max
    with pytest.raises(ValueError, match="Ts"):
        SingleLoopSettings.from_loops(outer, dataclasses.replace(inner, Ts=0.1))


@pytest.mark.parametrize("laguerre", [None, LaguerreSettings()], ids=["standard", "laguerre"])
def test_unconstrained_solution_is_the_closed_form(laguerre: LaguerreSettings | None) -> None:
    rng = np.random.default_rng(1)
    big = (1e7,) * 5
    s = SingleLoopSettings(
        laguerre=laguerre, jacobian="frozen", collision=NO_CA, du_max=big,
        du_min=tuple(-b for b in big), tau_max=big, tau_min=tuple(-b for b in big),
        u_max=big, u_min=tuple(-b for b in big),
    )  # fmt: skip
    state = random_state(rng, s)
    ctrl = SingleLoop(s, PARAMS, DaqpSolver())
    A, D = np.empty((10, 10)), np.empty(10)
    velocity_model(PARAMS.packed(), state["nu"], np.zeros(5), s.Ts, FORM_OMEGA, A, D)  # type: ignore[arg-type]
    pred = single_loop_prediction(
        np.tile(state["eta"], (s.Np, 1)), s.Ts, A[:5, :5], A[:5, 5:], ctrl.basis
    )
    rows = np.arange(s.Np * 10).reshape(s.Np, 10)[:, :5].ravel()
    G, Phi = pred.Gamma[rows], pred.Phi[rows]
    Qf, Qn = np.diag(np.tile(s.Q_f, s.Np)), np.diag(np.tile(s.Q_n, s.Np))
    R = np.diag(np.tile(s.R, s.Nc)) if laguerre is None else np.diag(np.repeat(s.R, laguerre.M))
    x = np.r_[state["eta"], state["nu"], state["tau_prev"]]
    y_j = state["neighbours"][0][0]  # type: ignore[index]
    W = R + G.T @ (Qf + Qn) @ G
    f = G.T @ Qf @ (Phi @ x - state["y_f"].ravel()) + G.T @ Qn @ (Phi @ x - y_j.ravel())  # type: ignore[union-attr]
    z = -np.linalg.solve(W, f)
    result = ctrl.solve(**state)  # type: ignore[arg-type]
    np.testing.assert_allclose(
        result.tau, state["tau_prev"] + (ctrl.basis.matrix @ z)[:5], rtol=1e-7, atol=1e-6
    )  # type: ignore[operator]
    assert result.velocity_slack == 0.0


@pytest.mark.parametrize("laguerre", [None, LaguerreSettings()], ids=["standard", "laguerre"])
def test_daqp_matches_cvxpy_and_bounds_hold(laguerre: LaguerreSettings | None) -> None:
    rng = np.random.default_rng(2)
    s = SingleLoopSettings(laguerre=laguerre)
    ctrl = SingleLoop(s, PARAMS, DaqpSolver())
    for k in range(4):
        state = random_state(rng, s)
        others = [np.asarray(state["eta"])[:3] + rng.uniform(-4, 4, 3) + np.zeros((s.Np, 3))]
        result = ctrl.solve(**state, others=others if k % 2 else [])  # type: ignore[arg-type]
        assert not result.stats.fallback
        tau_prev = np.asarray(state["tau_prev"])
        assert np.all(result.tau >= np.array(s.tau_min) - 1e-9) and np.all(
            result.tau <= np.array(s.tau_max) + 1e-9
        )
        du = result.tau - tau_prev
        assert np.all(du >= np.array(s.du_min) - 1e-9) and np.all(du <= np.array(s.du_max) + 1e-9)
        problem = ctrl.last_problem
        assert problem is not None
        x_daqp, x_ref = DaqpSolver().solve(problem).x, CvxpyReference().solve(problem).x
        assert x_daqp is not None and x_ref is not None
        # R = 1e-4 on forces in N makes lambda_min(H) ~ 1e-4: an objective accurate to 1e-9
        # leaves the minimiser uncertain by ~1e-3, so compare optimal values and feasibility
        # (DAQP's optimum is within 1.2e-9 of the reference's here, relative).
        scale = 1 + abs(problem.objective(x_ref))
        assert problem.objective(x_daqp) <= problem.objective(x_ref) + 1e-8 * scale
        rows = problem.A @ x_daqp
        assert np.all(rows >= problem.bl - 1e-9) and np.all(rows <= problem.bu + 1e-9)


def test_velocity_bounds_are_soft() -> None:
    """A pitch rate far above u_max cannot meet (24) at k+1: the slack absorbs it."""
    s = SingleLoopSettings(collision=NO_CA)
    state = random_state(np.random.default_rng(3), s)
    # q = 0.5 rad/s against u_max = 0.05: damping and 7 N m remove at most ~0.35 per step
    state["nu"] = np.array([0.5, 0.0, 0.0, 0.5, 0.0])
    result = SingleLoop(s, PARAMS, DaqpSolver()).solve(**state)  # type: ignore[arg-type]
    assert not result.stats.fallback
    assert result.velocity_slack > 0.09
    assert result.nu_plan[0, 3] - 0.05 <= result.velocity_slack + 1e-9


def test_plan_follows_the_model() -> None:
    s = SingleLoopSettings(jacobian="frozen", collision=NO_CA)
    state = random_state(np.random.default_rng(4), s)
    result = SingleLoop(s, PARAMS, DaqpSolver()).solve(**state)  # type: ignore[arg-type]
    A, D = np.empty((10, 10)), np.empty(10)
    velocity_model(PARAMS.packed(), state["nu"], np.zeros(5), s.Ts, FORM_OMEGA, A, D)  # type: ignore[arg-type]
    eta, nu = np.array(state["eta"]), np.array(state["nu"])
    J = kinematics_matrix(eta)
    for l in range(s.Np):
        eta = eta + s.Ts * J @ nu
        nu = A[:5, :5] @ nu + A[:5, 5:] @ result.tau_plan[l]
        np.testing.assert_allclose(result.y_plan[l], eta, atol=1e-6)
        np.testing.assert_allclose(result.nu_plan[l], nu, atol=1e-8)


def test_laguerre_with_zero_pole_equals_standard() -> None:
    rng = np.random.default_rng(5)
    std = SingleLoopSettings(Nc=4)
    lag = dataclasses.replace(std, laguerre=LaguerreSettings(a=(0.0,) * 5, M=(4,) * 5))
    a_ctrl = SingleLoop(std, PARAMS, DaqpSolver(tolerance=1e-12))
    b_ctrl = SingleLoop(lag, PARAMS, DaqpSolver(tolerance=1e-12))
    for _ in range(4):
        state = random_state(rng, std)
        a_ctrl.reset()
        b_ctrl.reset()
        np.testing.assert_allclose(
            a_ctrl.solve(**state).tau,
            b_ctrl.solve(**state).tau,
            rtol=1e-9,
            atol=1e-6,  # type: ignore[arg-type]
        )


class FailingSolver:
    name = "failing"

    def solve(self, problem: QpProblem, warm_start: np.ndarray | None = None) -> QpSolution:
        return QpSolution(None, False, "iteration_limit", 1000, 1e-4, -1)


def test_solver_failure_falls_back() -> None:
    s = SingleLoopSettings()
    ctrl = SingleLoop(s, PARAMS, FailingSolver())
    state = random_state(np.random.default_rng(6), s)
    result = ctrl.solve(**state)  # type: ignore[arg-type]
    assert result.stats.fallback and result.stats.status == "iteration_limit"
    assert ctrl.fallbacks == 1
    np.testing.assert_array_equal(result.tau, state["tau_prev"])
