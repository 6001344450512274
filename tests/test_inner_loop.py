"""Inner-loop DMPC (eqs. 34-42, 50-53) against (34), closed forms, cvxpy and bounds."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from auvdmpc.mpc.inner_loop import InnerLoop, velocity_model
from auvdmpc.mpc.prediction import lti_prediction
from auvdmpc.mpc.qp import CvxpyReference, DaqpSolver, QpProblem, QpSolution
from auvdmpc.mpc.settings import InnerLoopSettings, LaguerreSettings, TerminalSettings
from auvdmpc.vehicle import coriolis_matrix, damping_matrix, torpedo
from auvdmpc.vehicle.model import FORM_OMEGA

PARAMS = torpedo()
LAGUERRE = LaguerreSettings()
WIDE = {"du_min": (-1e7,) * 5, "du_max": (1e7,) * 5, "tau_min": (-1e7,) * 5, "tau_max": (1e7,) * 5}


def paper_model(nu: np.ndarray, tau_d_hat: np.ndarray, Ts: float) -> tuple[np.ndarray, ...]:
    """A_iv, B_iv, C_iv, D_iv of (35) written out with numpy."""
    p = PARAMS.packed()
    Minv = np.diag(1.0 / PARAMS.inertia_diagonal)
    CD = coriolis_matrix(p, nu, FORM_OMEGA) + damping_matrix(p, nu)
    A = np.block([[np.eye(5) - Minv @ (Ts * CD), Minv * Ts], [np.zeros((5, 5)), np.eye(5)]])
    B = np.vstack([Minv * Ts, np.eye(5)])
    C = np.hstack([np.eye(5), np.zeros((5, 5))])
    D = np.concatenate([Minv @ (Ts * tau_d_hat), np.zeros(5)])
    return A, B, C, D


def random_state(rng: np.random.Generator, s: InnerLoopSettings) -> dict[str, np.ndarray]:
    nu = rng.uniform(-1, 1, 5) * [1.5, 1.0, 1.0, 0.05, 0.2]
    return {
        "nu": nu,
        "tau_prev": rng.uniform(np.array(s.tau_min), np.array(s.tau_max)),
        "tau_d_hat": rng.normal(0, 20, 5) * [1, 1, 1, 0.1, 0.1],
        "v_ref": nu + rng.uniform(-0.3, 0.3, (s.Np, 5)) * [1, 1, 1, 0.05, 0.1],
    }


def test_velocity_model_is_eq_34() -> None:
    rng = np.random.default_rng(0)
    nu, dh = rng.normal(0, 1, 5), rng.normal(0, 10, 5)
    A, D = np.empty((10, 10)), np.empty(10)
    velocity_model(PARAMS.packed(), nu, dh, 0.5, FORM_OMEGA, A, D)
    A_ref, _, _, D_ref = paper_model(nu, dh, 0.5)
    np.testing.assert_allclose(A, A_ref, rtol=0, atol=1e-15)
    np.testing.assert_allclose(D, D_ref, rtol=0, atol=1e-15)


@pytest.mark.parametrize("laguerre", [None, LAGUERRE], ids=["standard", "laguerre"])
def test_unconstrained_solution_is_the_closed_form(laguerre: LaguerreSettings | None) -> None:
    """z = -W^-1 f with W, f of (42) / (53) from the paper's matrices."""
    rng = np.random.default_rng(1)
    s = InnerLoopSettings(laguerre=laguerre, **WIDE)  # type: ignore[arg-type]
    state = random_state(rng, s)
    ctrl = InnerLoop(s, PARAMS, DaqpSolver())
    A, B, C, D = paper_model(state["nu"], state["tau_d_hat"], s.Ts)
    pred = lti_prediction(A, B, C, D, ctrl.basis)
    Q = np.diag(np.tile(s.Q, s.Np))
    R = np.diag(np.tile(s.R, s.Nc)) if laguerre is None else np.diag(np.repeat(s.R, laguerre.M))
    x = np.r_[state["nu"], state["tau_prev"]]
    W = R + pred.Gamma.T @ Q @ pred.Gamma
    f = pred.Gamma.T @ Q @ (pred.Phi @ x + pred.offset - state["v_ref"].ravel())
    z = -np.linalg.solve(W, f)
    result = ctrl.solve(**state)
    np.testing.assert_allclose(
        result.tau, state["tau_prev"] + (ctrl.basis.matrix @ z)[:5], rtol=1e-9, atol=1e-8
    )
    np.testing.assert_allclose(result.nu_plan, pred.outputs(x, z), rtol=1e-9, atol=1e-9)


def test_plan_follows_eq_34() -> None:
    """nu_plan is the model (34) driven by tau_plan with the frozen C*, D*, tau_d_hat."""
    rng = np.random.default_rng(2)
    s = InnerLoopSettings(laguerre=LAGUERRE)
    state = random_state(rng, s)
    result = InnerLoop(s, PARAMS, DaqpSolver()).solve(**state)
    A, _, _, D = paper_model(state["nu"], state["tau_d_hat"], s.Ts)
    nu = state["nu"].copy()
    for l in range(s.Np):
        nu = A[:5, :5] @ nu + A[:5, 5:] @ result.tau_plan[l] + D[:5]
        np.testing.assert_allclose(result.nu_plan[l], nu, atol=1e-6)


@pytest.mark.parametrize("wide", [True, False], ids=["unconstrained", "paper-bounds"])
def test_laguerre_with_zero_pole_equals_standard(wide: bool) -> None:
    rng = np.random.default_rng(3)
    extra = WIDE if wide else {}
    std = InnerLoopSettings(**extra)  # type: ignore[arg-type]
    lag = dataclasses.replace(std, laguerre=LaguerreSettings(a=(0.0,) * 5, M=(std.Nc,) * 5))
    a_ctrl = InnerLoop(std, PARAMS, DaqpSolver(tolerance=1e-12))
    b_ctrl = InnerLoop(lag, PARAMS, DaqpSolver(tolerance=1e-12))
    for _ in range(6):
        state = random_state(rng, std)
        a, b = a_ctrl.solve(**state), b_ctrl.solve(**state)
        np.testing.assert_allclose(a.tau, b.tau, rtol=1e-12, atol=1e-8)


@pytest.mark.parametrize("laguerre", [None, LAGUERRE], ids=["standard", "laguerre"])
def test_daqp_matches_cvxpy(laguerre: LaguerreSettings | None) -> None:
    rng = np.random.default_rng(4)
    s = InnerLoopSettings(laguerre=laguerre)
    ctrl = InnerLoop(s, PARAMS, DaqpSolver())
    active = 0
    for _ in range(5):
        result = ctrl.solve(**random_state(rng, s))
        active += result.stats.active_set_size > 0
        problem = ctrl.last_problem
        assert problem is not None
        x_daqp, x_ref = DaqpSolver().solve(problem).x, CvxpyReference().solve(problem).x
        assert x_daqp is not None and x_ref is not None
        np.testing.assert_allclose(x_daqp, x_ref, rtol=1e-8, atol=1e-6)
    assert active > 0


@pytest.mark.parametrize("laguerre", [None, LAGUERRE], ids=["standard", "laguerre"])
def test_applied_force_respects_38_and_39(laguerre: LaguerreSettings | None) -> None:
    rng = np.random.default_rng(5)
    s = InnerLoopSettings(laguerre=laguerre)
    ctrl = InnerLoop(s, PARAMS, DaqpSolver())
    for _ in range(25):
        state = random_state(rng, s)
        state["v_ref"] = state["v_ref"] + rng.normal(0, 2, (1, 5))  # demand saturation
        result = ctrl.solve(**state)
        assert not result.stats.fallback
        du = result.tau - state["tau_prev"]
        assert np.all(result.tau >= np.array(s.tau_min) - 1e-9)
        assert np.all(result.tau <= np.array(s.tau_max) + 1e-9)
        assert np.all(du >= np.array(s.du_min) - 1e-9) and np.all(du <= np.array(s.du_max) + 1e-9)


def test_terminal_constraint_zeroes_the_terminal_velocity_error() -> None:
    base = InnerLoopSettings(laguerre=LAGUERRE)
    on = dataclasses.replace(base, terminal=TerminalSettings(enabled=True))
    nu = np.array([0.8, 0.05, 0.0, 0.0, 0.02])
    p = PARAMS.packed()
    # start in equilibrium (tau = (C + D) nu) and ask for a small, reachable change
    state = {
        "nu": nu,
        "tau_prev": (coriolis_matrix(p, nu, FORM_OMEGA) + damping_matrix(p, nu)) @ nu,
        "tau_d_hat": np.zeros(5),
        "v_ref": np.tile(nu + np.array([0.1, 0.0, 0.05, 0.0, 0.01]), (base.Np, 1)),
    }
    free = InnerLoop(base, PARAMS, DaqpSolver()).solve(**state)
    held = InnerLoop(on, PARAMS, DaqpSolver()).solve(**state)
    assert np.max(np.abs(free.nu_plan[-1] - state["v_ref"][-1])) > 1e-4
    assert np.max(np.abs(held.nu_plan[-1] - state["v_ref"][-1])) < 1e-7
    assert held.stats.slack < 1e-9


class FailingSolver:
    name = "failing"

    def __init__(self) -> None:
        self.inner = DaqpSolver()
        self.fail = True

    def solve(self, problem: QpProblem, warm_start: np.ndarray | None = None) -> QpSolution:
        if self.fail:
            raise RuntimeError("forced failure")
        return self.inner.solve(problem, warm_start)


def test_solver_failure_falls_back() -> None:
    s = InnerLoopSettings()
    solver = FailingSolver()
    ctrl = InnerLoop(s, PARAMS, solver)
    state = random_state(np.random.default_rng(7), s)
    held = ctrl.solve(**state)
    assert held.stats.fallback and ctrl.fallbacks == 1
    np.testing.assert_array_equal(held.tau, state["tau_prev"])
    solver.fail = False
    good = ctrl.solve(**state)
    solver.fail = True
    shifted = ctrl.solve(state["nu"], good.tau, state["tau_d_hat"], state["v_ref"])
    assert shifted.stats.fallback and ctrl.fallbacks == 2
    np.testing.assert_allclose(shifted.tau, good.tau_plan[1], atol=1e-12)


def test_settings_validation() -> None:
    with pytest.raises(ValueError, match="tau_min"):
        InnerLoopSettings(tau_min=(400, -500, -500, -7, -10))
    with pytest.raises(ValueError, match="Q"):
        InnerLoopSettings(Q=(10, 10, 0, 10, 10))
    with pytest.raises(ValueError, match=r"terminal\.penalty"):
        TerminalSettings(enabled=True, penalty=-1.0)
    with pytest.raises(ValueError, match="params"):
        InnerLoop(InnerLoopSettings(), "torpedo", DaqpSolver())  # type: ignore[arg-type]
