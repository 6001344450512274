"""Outer-loop DMPC (eqs. 18-33) against closed forms, cvxpy and closed-loop behaviour."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from auvdmpc.mpc.outer_loop import OuterLoop, TrackingTerms
from auvdmpc.mpc.prediction import integrator_chain_prediction
from auvdmpc.mpc.qp import CvxpyReference, DaqpSolver, QpProblem, QpSolution
from auvdmpc.mpc.settings import CollisionSettings, LaguerreSettings, OuterLoopSettings
from auvdmpc.vehicle.model import kinematics_matrix

LAGUERRE = LaguerreSettings()
WIDE = {"du_min": (-1e6,) * 5, "du_max": (1e6,) * 5, "u_min": (-1e6,) * 5, "u_max": (1e6,) * 5}
NO_CA = CollisionSettings(enabled=False)


def helix(t: np.ndarray) -> np.ndarray:
    """Eq. (66) with the tangent attitudes of docs/decisions.md "Reference and formation"."""
    w = 0.005 * np.pi
    out = np.zeros((t.size, 5))
    out[:, 0] = 30 * np.cos(w * t)
    out[:, 1] = 30 * np.sin(w * t)
    out[:, 2] = -0.05 * t - 3
    out[:, 3] = np.arctan2(0.05, 30 * w)
    out[:, 4] = w * t + np.pi / 2
    return out


def random_state(rng: np.random.Generator, s: OuterLoopSettings) -> dict[str, object]:
    """A controller input drawn from the paper's Section 4 ranges."""
    eta = np.array(
        [rng.uniform(10, 40), rng.uniform(0, 30), rng.uniform(-10, 0),
         rng.uniform(-np.pi / 18, np.pi / 18), rng.uniform(0, np.pi)]
    )  # fmt: skip
    v_prev = rng.uniform(np.array(s.u_min), np.array(s.u_max))
    t = rng.uniform(0, 600) + s.Ts * np.arange(1, s.Np + 1)
    y_f = helix(t) + np.array([0, 0, 6.5, 0, 0])
    y_j = helix(t) + np.array([0, -7.5, 0, 0, 0]) + rng.normal(0, 3, (1, 5)) * [1, 1, 1, 0.05, 0.3]
    return {
        "eta": eta,
        "v_prev": v_prev,
        "y_f": y_f,
        "neighbours": [(y_j, np.array([0, 7.5, 6.5, 0, 0]), 1.0)],
    }


def paper_cost(
    s: OuterLoopSettings, state: dict[str, object], nominal: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """W and f of eq. (32) from H_ix, H_iu of (23), the weights of (30) and R_i1."""
    ctrl = OuterLoop(s, DaqpSolver())
    pred = integrator_chain_prediction(nominal, s.Ts, ctrl.basis)
    x = np.r_[state["eta"], state["v_prev"]]
    Qf = np.diag(np.tile(s.Q_f, s.Np))
    Qn = np.diag(np.tile(s.Q_n, s.Np))
    y_j, r_ij, a = state["neighbours"][0]  # type: ignore[index]
    G = pred.Gamma
    if s.laguerre is None:
        R = np.diag(np.tile(s.R, s.Nc))
    else:
        R = np.diag(np.repeat(s.R, s.laguerre.M))
    W = R + G.T @ Qf @ G + a * G.T @ Qn @ G
    Yf = np.asarray(state["y_f"]).ravel()
    Yij = (np.asarray(y_j) + r_ij).ravel()
    f = G.T @ Qf @ (pred.Phi @ x - Yf) + a * G.T @ Qn @ (pred.Phi @ x - Yij)
    return W, f


@pytest.mark.parametrize("laguerre", [None, LAGUERRE], ids=["standard", "laguerre"])
def test_unconstrained_solution_is_the_closed_form(laguerre: LaguerreSettings | None) -> None:
    rng = np.random.default_rng(1)
    s = OuterLoopSettings(laguerre=laguerre, jacobian="frozen", collision=NO_CA, **WIDE)  # type: ignore[arg-type]
    state = random_state(rng, s)
    # Angles within pi of the vehicle's so that (32) needs no wrapping.
    state["eta"][4] = state["y_f"][0, 4]  # type: ignore[index]
    W, f = paper_cost(s, state, np.tile(state["eta"], (s.Np, 1)))
    z_star = -np.linalg.solve(W, f)
    ctrl = OuterLoop(s, DaqpSolver())
    result = ctrl.solve(**state)  # type: ignore[arg-type]
    du0 = (ctrl.basis.matrix @ z_star)[:5]
    # far from the reference the unconstrained moves are large (hundreds of m/s)
    np.testing.assert_allclose(
        result.v_cmd, np.asarray(state["v_prev"]) + du0, rtol=1e-7, atol=1e-8
    )
    problem = ctrl.last_problem
    assert problem is not None
    np.testing.assert_allclose(problem.H, W, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(problem.f, f, rtol=1e-12, atol=1e-8)


def test_variable_count_of_the_laguerre_qp() -> None:
    standard = OuterLoop(OuterLoopSettings(Nc=8, collision=NO_CA), DaqpSolver())
    laguerre = OuterLoop(OuterLoopSettings(Nc=8, laguerre=LAGUERRE, collision=NO_CA), DaqpSolver())
    assert (standard.n_parameters, laguerre.n_parameters) == (40, 15)
    state = random_state(np.random.default_rng(2), standard.settings)
    standard.solve(**state)  # type: ignore[arg-type]
    laguerre.solve(**state)  # type: ignore[arg-type]
    assert standard.last_problem is not None and laguerre.last_problem is not None
    assert standard.last_problem.H.shape == (40, 40)
    assert laguerre.last_problem.H.shape == (15, 15)


@pytest.mark.parametrize("wide", [True, False], ids=["unconstrained", "paper-bounds"])
def test_laguerre_with_zero_pole_equals_standard(wide: bool) -> None:
    """docs/decisions.md "Laguerre": a = 0, M = Nc gives the standard controller's moves."""
    rng = np.random.default_rng(3)
    Nc = 4
    extra = WIDE if wide else {}
    std = OuterLoopSettings(Nc=Nc, **extra)  # type: ignore[arg-type]
    lag = dataclasses.replace(std, laguerre=LaguerreSettings(a=(0.0,) * 5, M=(Nc,) * 5))
    c_std, c_lag = (
        OuterLoop(std, DaqpSolver(tolerance=1e-12)),
        OuterLoop(lag, DaqpSolver(tolerance=1e-12)),
    )
    for _ in range(6):
        state = random_state(rng, std)
        if wide:
            # near the reference, so the unconstrained moves are O(1) like in tracking
            state["eta"] = np.asarray(state["y_f"])[0] + rng.normal(0, 0.5, 5) * [
                1,
                1,
                1,
                0.05,
                0.1,
            ]
            state["v_prev"] = np.zeros(5)
        near = np.asarray(state["eta"])[:3] + rng.uniform(-3, 3, 3) + np.zeros((std.Np, 3))
        others = [] if wide else [near]
        c_std.reset()  # independent draws: no plan history (J along slightly different plans)
        c_lag.reset()
        a = c_std.solve(**state, others=others)  # type: ignore[arg-type]
        b = c_lag.solve(**state, others=others)  # type: ignore[arg-type]
        np.testing.assert_allclose(a.v_cmd, b.v_cmd, rtol=0, atol=1e-8)
        np.testing.assert_allclose(a.y_plan, b.y_plan, rtol=0, atol=1e-7)


@pytest.mark.parametrize("laguerre", [None, LAGUERRE], ids=["standard", "laguerre"])
def test_daqp_matches_cvxpy_on_controller_problems(laguerre: LaguerreSettings | None) -> None:
    rng = np.random.default_rng(4)
    # independent random states in a row: no commitment to the previous (unrelated) plan,
    # which binds consecutive plans only (docs/safety.md A4)
    s = OuterLoopSettings(laguerre=laguerre, collision=CollisionSettings(commitment=0.0))
    ctrl = OuterLoop(s, DaqpSolver())
    reference = CvxpyReference()
    with_ca = 0
    for _ in range(5):
        state = random_state(rng, s)
        others = [np.asarray(state["eta"])[:3] + rng.uniform(-4, 4, 3) + np.zeros((s.Np, 3))]
        ctrl.solve(**state, others=others)  # type: ignore[arg-type]
        problem = ctrl.last_problem
        assert problem is not None
        with_ca += problem.n_variables > ctrl.n_parameters
        daqp_sol = DaqpSolver().solve(problem)
        ref = reference.solve(problem)
        assert daqp_sol.x is not None and ref.x is not None
        np.testing.assert_allclose(daqp_sol.x, ref.x, rtol=0, atol=1e-6)
    assert with_ca > 0


@pytest.mark.parametrize("laguerre", [None, LAGUERRE], ids=["standard", "laguerre"])
def test_commanded_velocity_respects_24_and_25(laguerre: LaguerreSettings | None) -> None:
    rng = np.random.default_rng(5)
    # independent random states in a row: no commitment to the previous (unrelated) plan,
    # which binds consecutive plans only (docs/safety.md A4)
    s = OuterLoopSettings(laguerre=laguerre, collision=CollisionSettings(commitment=0.0))
    ctrl = OuterLoop(s, DaqpSolver())
    lo, hi = np.array(s.u_min), np.array(s.u_max)
    dlo, dhi = np.array(s.du_min), np.array(s.du_max)
    for _ in range(25):
        state = random_state(rng, s)
        v_prev = np.asarray(state["v_prev"])
        result = ctrl.solve(**state)  # type: ignore[arg-type]
        assert not result.stats.fallback
        assert np.all(result.v_cmd >= lo - 1e-9) and np.all(result.v_cmd <= hi + 1e-9)
        du = result.v_cmd - v_prev
        assert np.all(du >= dlo - 1e-9) and np.all(du <= dhi + 1e-9)
        # the whole plan respects the bounds at every sample, up to the solver tolerance
        plan_du = np.diff(np.vstack([v_prev, result.v_plan]), axis=0)
        assert np.all(result.v_plan >= lo - 1e-7) and np.all(result.v_plan <= hi + 1e-7)
        assert np.all(plan_du >= dlo - 1e-7) and np.all(plan_du <= dhi + 1e-7)


def test_angle_references_are_wrapped() -> None:
    """A reference psi shifted by whole turns gives the same command (docs/decisions.md
    "Reference and formation")."""
    s = OuterLoopSettings(collision=NO_CA)
    state = random_state(np.random.default_rng(6), s)
    shifted = dict(state)
    y_f = np.array(state["y_f"])
    y_f[:, 4] += 4 * np.pi
    y_f[:, 3] -= 2 * np.pi
    shifted["y_f"] = y_f
    a = OuterLoop(s, DaqpSolver()).solve(**state)  # type: ignore[arg-type]
    b = OuterLoop(s, DaqpSolver()).solve(**shifted)  # type: ignore[arg-type]
    np.testing.assert_allclose(a.v_cmd, b.v_cmd, atol=1e-9)


def test_jacobian_along_the_previous_plan() -> None:
    """jacobian='plan' evaluates J_m at the previous plan's rows, 'frozen' at eta(k)."""
    rng = np.random.default_rng(7)
    for mode in ("plan", "frozen"):
        s = OuterLoopSettings(jacobian=mode, collision=NO_CA)
        ctrl = OuterLoop(s, DaqpSolver())
        state = random_state(rng, s)
        first = ctrl.solve(**state)  # type: ignore[arg-type]
        eta = first.y_plan[0]
        second = ctrl.solve(eta, first.v_cmd, state["y_f"], state["neighbours"])  # type: ignore[arg-type]
        nominal = np.vstack([eta, first.y_plan[1:]]) if mode == "plan" else np.tile(eta, (s.Np, 1))
        pose, expected = eta.copy(), np.empty((s.Np, 5))
        for m in range(s.Np):
            pose = pose + s.Ts * kinematics_matrix(nominal[m]) @ second.v_plan[m]
            expected[m] = pose
        np.testing.assert_allclose(second.y_plan, expected, atol=1e-8)


class ToggleSolver:
    """Wraps DAQP; fails (returns a failure, or raises) while ``mode`` says so."""

    name = "toggle"

    def __init__(self) -> None:
        self.inner = DaqpSolver()
        self.mode = "ok"

    def solve(self, problem: QpProblem, warm_start: np.ndarray | None = None) -> QpSolution:
        if self.mode == "fail":
            return QpSolution(None, False, "infeasible", 3, 1e-6, -1)
        if self.mode == "raise":
            raise RuntimeError("forced failure")
        return self.inner.solve(problem, warm_start)


@pytest.mark.parametrize("mode", ["fail", "raise"])
def test_solver_failure_falls_back(mode: str) -> None:
    s = OuterLoopSettings()
    solver = ToggleSolver()
    ctrl = OuterLoop(s, solver)
    state = random_state(np.random.default_rng(8), s)
    solver.mode = mode
    held = ctrl.solve(**state)  # type: ignore[arg-type]
    assert held.stats.fallback and ctrl.fallbacks == 1
    np.testing.assert_allclose(held.v_cmd, np.clip(state["v_prev"], s.u_min, s.u_max))  # type: ignore[arg-type]
    solver.mode = "ok"
    good = ctrl.solve(**state)  # type: ignore[arg-type]
    assert not good.stats.fallback
    solver.mode = mode
    shifted = ctrl.solve(state["eta"], good.v_cmd, state["y_f"], state["neighbours"])  # type: ignore[arg-type]
    assert shifted.stats.fallback and ctrl.fallbacks == 2
    np.testing.assert_allclose(shifted.v_cmd, good.v_plan[1], atol=1e-12)
    np.testing.assert_allclose(shifted.v_plan[:-1], good.v_plan[1:], atol=1e-12)


def _head_on(collision: CollisionSettings, steps: int = 40) -> tuple[float, float]:
    """Two outer loops driven at each other, perfect velocity tracking, Jacobi exchange."""
    s = OuterLoopSettings(collision=collision)
    Np, Ts = s.Np, s.Ts
    ctrls = [OuterLoop(s, DaqpSolver()), OuterLoop(s, DaqpSolver())]
    eta = [np.array([0.0, 0.0, -5.0, 0.0, 0.0]), np.array([24.0, 0.3, -5.0, 0.0, np.pi])]
    v_prev = [np.zeros(5), np.zeros(5)]
    plans: list[np.ndarray | None] = [None, None]
    realised, predicted = np.inf, np.inf
    for k in range(steps):
        t = (k + np.arange(1, Np + 1)) * Ts
        refs = [
            np.column_stack([1.0 * t, 0 * t, -5 + 0 * t, 0 * t, 0 * t]),
            np.column_stack([24.0 - 1.0 * t, 0.3 + 0 * t, -5 + 0 * t, 0 * t, np.pi + 0 * t]),
        ]
        shifted = []
        for i in range(2):
            plan = plans[i]
            if plan is None:
                shifted.append(np.tile(eta[i][:3], (Np, 1)))
            else:
                shifted.append(np.vstack([plan[1:, :3], plan[-1:, :3]]))
        results = [
            ctrls[i].solve(eta[i], v_prev[i], refs[i], (), [shifted[1 - i]]) for i in range(2)
        ]
        for i in range(2):
            plans[i] = results[i].y_plan
            v_prev[i] = results[i].v_cmd
            eta[i] = eta[i] + Ts * kinematics_matrix(eta[i]) @ results[i].v_cmd
        predicted = min(
            predicted,
            float(
                np.min(np.linalg.norm(results[0].y_plan[:, :3] - results[1].y_plan[:, :3], axis=1))
            ),
        )
        realised = min(realised, float(np.linalg.norm(eta[0][:3] - eta[1][:3])))
    return realised, predicted


def test_collision_avoidance_keeps_r_s_head_on() -> None:
    realised, predicted = _head_on(CollisionSettings())
    assert realised >= 3.0
    assert predicted >= 3.0
    realised_off, _ = _head_on(CollisionSettings(enabled=False))
    assert realised_off < 3.0


def test_paper_form_builds_rows_and_reports_slack() -> None:
    s = OuterLoopSettings(collision=CollisionSettings(form="paper"))
    state = random_state(np.random.default_rng(9), s)
    state["v_prev"] = np.zeros(5)  # the own nominal (free response) stays within r_d
    other = np.asarray(state["eta"])[:3] + np.array([1.0, 0.0, 0.0])
    result = OuterLoop(s, DaqpSolver()).solve(**state, others=[np.tile(other, (s.Np, 1))])  # type: ignore[arg-type]
    assert result.n_ca_rows == s.Np
    assert result.stats.slack > 0  # 1 m apart now: (27) cannot hold at the first sample
    assert not result.stats.fallback


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"Nc": 21}, "Nc"),
        ({"Q_f": (1, 1, 1, 1, 0)}, "Q_f"),
        ({"R": (1, 1, -1, 1, 1)}, "R"),
        ({"u_min": (2, -1, -1, -1, -1)}, "u_min"),
        ({"du_min": (0.1, -1, -1, -1, -1)}, "du_min"),
        ({"jacobian": "exact"}, "jacobian"),
        ({"constraint_sample_indices": (0, 25)}, "constraint_sample_indices"),
        ({"laguerre": LaguerreSettings(M=(3, 3, 3, 3, 30))}, "laguerre.M"),
        ({"Ts": 0.0}, "Ts"),
    ],
)
def test_settings_validation(changes: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        OuterLoopSettings(**changes)  # type: ignore[arg-type]


def test_collision_and_laguerre_validation() -> None:
    with pytest.raises(ValueError, match="r_d"):
        CollisionSettings(r_s=3.0, r_d=2.0)
    with pytest.raises(ValueError, match="form"):
        CollisionSettings(form="circle")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"laguerre\.a"):
        LaguerreSettings(a=(0.7, 0.7, 1.0, 0.7, 0.7))


def test_bad_inputs_raise_value_error() -> None:
    s = OuterLoopSettings()
    ctrl = OuterLoop(s, DaqpSolver())
    state = random_state(np.random.default_rng(10), s)
    with pytest.raises(ValueError, match="y_f"):
        ctrl.solve(state["eta"], state["v_prev"], np.zeros((3, 5)))  # type: ignore[arg-type]
    bad = np.array(state["eta"])
    bad[0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        ctrl.solve(bad, state["v_prev"], state["y_f"])  # type: ignore[arg-type]


def test_no_leader_and_no_neighbour_gives_a_finite_move() -> None:
    """A vehicle that hears nobody has no tracking term in (30); the QP still solves."""
    from auvdmpc.mpc import OuterLoop, OuterLoopSettings, make_solver

    loop = OuterLoop(OuterLoopSettings(), make_solver("daqp", 1000, 1e-9))
    res = loop.solve(np.zeros(5), np.array([0.5, 0.0, 0.0, 0.0, 0.0]), None, (), ())
    assert np.all(np.isfinite(res.v_cmd))
    assert not res.stats.fallback


def test_tracking_terms_combine_as_the_sum_of_30() -> None:
    """sum_t w_t (y_t + r_t) and sum_t w_t, angles moved within pi of the vehicle's, over
    a leader term and several neighbours (buffers grow; a_ij = 0 drops a term)."""
    rng = np.random.default_rng(11)
    Np = 6
    Q_f, Q_n = np.array([1.0, 2, 3, 4, 5]), np.array([5.0, 4, 3, 2, 1])
    terms = TrackingTerms(Np, Q_f, Q_n)
    eta = np.array([0.0, 0, 0, 0.1, 0.2])
    for n_neighbours in (0, 1, 3, 2):
        y_f = rng.normal(size=(Np, 5))
        y_f[:, 4] += 2 * np.pi  # one turn ahead: wrapped back
        neighbours = [
            (rng.normal(size=(Np, 5)), rng.normal(size=5), float(a))
            for a in rng.choice([0.0, 0.5, 2.0], n_neighbours)
        ]
        weight, weighted = terms.combine(eta, y_f, neighbours)
        expected_w = Q_f.copy()
        shifted = y_f.copy()
        shifted[:, 4] -= 2 * np.pi
        expected = Q_f * shifted
        for y_j, r_ij, a in neighbours:
            expected_w = expected_w + a * Q_n
            expected = expected + a * Q_n * (y_j + r_ij)
        np.testing.assert_allclose(weight, expected_w, rtol=1e-15)
        np.testing.assert_allclose(weighted, expected, rtol=1e-13, atol=1e-13)
    none_w, none = terms.combine(eta, None, [])
    assert not none_w.any() and not none.any()


@pytest.mark.parametrize(
    ("neighbour", "match"),
    [
        ((np.zeros((6, 5)), np.zeros(5)), r"neighbours\[0\]: expected \(y_j, r_ij, a_ij\)"),
        ((np.zeros((6, 5)), np.zeros(5), -1.0), r"neighbours\[0\]: expected a_ij >= 0"),
        ((np.zeros((6, 5)), np.zeros(5), np.nan), r"neighbours\[0\]: expected a_ij >= 0"),
        ((np.zeros((5, 5)), np.zeros(5), 1.0), r"neighbours\[0\]\.y_j: expected shape \(6, 5\)"),
        ((np.zeros((6, 5)), np.zeros(4), 1.0), r"neighbours\[0\]\.r_ij: expected shape \(5,\)"),
    ],
)
def test_tracking_terms_name_the_bad_neighbour(neighbour: tuple, match: str) -> None:
    terms = TrackingTerms(6, np.ones(5), np.ones(5))
    with pytest.raises(ValueError, match=match):
        terms.combine(np.zeros(5), None, [neighbour])
    # lists are accepted where arrays are expected
    w, _ = terms.combine(np.zeros(5), None, [(np.zeros((6, 5)).tolist(), [0, 0, 0, 0, 0], 1)])
    np.testing.assert_array_equal(w, np.ones(5))


class _WholeQp:
    """Not a DaqpSolver: the outer loop hands it the whole (unsplit) QP."""

    name = "whole"

    def __init__(self) -> None:
        self._solver = DaqpSolver()

    def solve(self, problem: QpProblem, warm_start: np.ndarray | None = None) -> QpSolution:
        return self._solver.solve(problem, warm_start)


@pytest.mark.parametrize("form", ["midpoint", "robust"])
def test_blocks_with_collision_rows_equal_the_whole_qp_as_the_row_count_changes(
    form: str,
) -> None:
    """The translation block with the soft collision rows and slack (26)-(28), refilled in
    place and rebuilt when the number of rows changes, solves the same QP as the whole
    problem: same move and slack over solves with 0, r, 2r, r, 0 rows (others 2-4 m away,
    inside r_s: the slack is used). The robust rows (docs/safety.md) have a radius per
    sample and the own nominal plan moves on: 0, r, > r, > 0, 0;
    the commitment is off here (these others jump from solve to solve; the commitment's
    rows are checked in closed loop, tests/test_safety_closed_loop.py)."""
    col = CollisionSettings(form=form, commitment=0.0)  # type: ignore[arg-type]
    s = OuterLoopSettings(collision=col)
    fast, whole = OuterLoop(s, DaqpSolver()), OuterLoop(s, _WholeQp())
    state = random_state(np.random.default_rng(12), s)
    own = np.asarray(state["eta"])[:3]
    rows_seen, slacks = [], []
    for n_others in (0, 1, 2, 1, 0):
        gaps = [np.array([2.0 + o, 0.5 * o, 0.0]) for o in range(n_others)]
        others = [np.tile(own + gap, (s.Np, 1)) for gap in gaps]
        a = fast.solve(**state, others=others)  # type: ignore[arg-type]
        b = whole.solve(**state, others=others)  # type: ignore[arg-type]
        rows_seen.append(a.n_ca_rows)
        slacks.append(a.stats.slack)
        assert a.n_ca_rows == b.n_ca_rows
        np.testing.assert_allclose(a.v_cmd, b.v_cmd, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.stats.slack, b.stats.slack, rtol=1e-7, atol=1e-9)
        state["v_prev"] = a.v_cmd
    r = rows_seen[1]
    if form == "midpoint":
        assert r > 0 and rows_seen == [0, r, 2 * r, r, 0]
    else:
        assert r > 0 and rows_seen[2] > r and rows_seen[3] > 0
        assert rows_seen[0] == rows_seen[4] == 0
    assert min(slacks[1:4]) > 0 and slacks[0] == slacks[4] == 0


def test_controllers_with_equal_settings_share_constants_but_not_state() -> None:
    """Equal settings give one LoopStructure (basis, bounds, block layout constants), read
    by every controller; each keeps its own QP buffers: interleaving two controllers'
    solves gives what each gives alone."""
    s = OuterLoopSettings()
    a, b = OuterLoop(s, DaqpSolver()), OuterLoop(s, DaqpSolver())
    assert a.basis is b.basis
    assert a.blocks is not None and b.blocks is not None
    assert a.blocks.layout.A_flat is b.blocks.layout.A_flat
    assert a.blocks.layout.H_flat is not b.blocks.layout.H_flat
    rng = np.random.default_rng(13)
    states = [random_state(rng, s) for _ in range(6)]
    alone = OuterLoop(s, DaqpSolver())
    expected_a = [alone.solve(**st).v_cmd for st in states[::2]]  # type: ignore[arg-type]
    alone = OuterLoop(s, DaqpSolver())
    expected_b = [alone.solve(**st).v_cmd for st in states[1::2]]  # type: ignore[arg-type]
    for i in range(3):
        got_a = a.solve(**states[2 * i]).v_cmd  # type: ignore[arg-type]
        got_b = b.solve(**states[2 * i + 1]).v_cmd  # type: ignore[arg-type]
        np.testing.assert_array_equal(got_a, expected_a[i])
        np.testing.assert_array_equal(got_b, expected_b[i])
    # a different bound gives a different structure
    wider = OuterLoop(dataclasses.replace(s, u_max=(2.0, 1.0, 1.0, 0.05, 0.2)), DaqpSolver())
    assert wider.basis is not a.basis


def test_soft_block_refill_with_hard_rows_traded_for_soft_rows_at_equal_total() -> None:
    """The block keeps one DAQP model per total of rows; a period with fewer hard rows and
    as many more soft ones (the commitment rows gone, more collision rows) reuses it. Its
    slack index per soft row must then grow too: the compiled assembly does not check
    bounds, and read past it (a segfault in a sweep run with 4 s old plans). Checked with
    the block's own result against one assembled from scratch."""
    s = OuterLoopSettings(collision=CollisionSettings(form="robust"))
    ctrl = OuterLoop(s, DaqpSolver())
    soft = ctrl._soft
    assert soft is not None
    n_z = ctrl.basis.n_parameters
    rng = np.random.default_rng(3)
    hard_rows = 6
    hard = (rng.normal(size=(hard_rows, n_z)), -np.ones(hard_rows), np.ones(hard_rows))
    first = soft.fill(rng.normal(size=(2, n_z)), rng.normal(size=2), hard)
    A_ca, lower = rng.normal(size=(2 + hard_rows, n_z)), rng.normal(size=2 + hard_rows)
    again = soft.fill(A_ca, lower, None)
    assert again is first  # the same model: the shape did not change
    fresh = OuterLoop(s, DaqpSolver())._soft
    assert fresh is not None
    reference = fresh.fill(A_ca, lower, None)
    np.testing.assert_array_equal(again.A, reference.A)
    np.testing.assert_array_equal(again.blower, reference.blower)
    n = again.A.shape[1] - 1
    assert np.all(again.A[-(2 + hard_rows) :, n] == 1.0)  # every soft row has its slack
