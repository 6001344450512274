"""The safety layer's math (auvdmpc.mpc.safety) against independent references.

* the reachable radius against brute force: random and extreme velocity sequences within
  the bounds, integrated by the outer model with the attitude integrated along them;
* nested sets: a plan consistent with a fresher message lies in the older message's set;
  with a commitment the balls themselves nest (triangle inequality, link by link);
* the robust row implies the true distance constraint;
* the braking plan respects every bound and ends at rest.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from auvdmpc.config import builtin_scenario, load_scenario, with_overrides
from auvdmpc.config.errors import ScenarioError
from auvdmpc.mpc.safety import (
    SafetyAction,
    SafetyParameters,
    UncertaintyModel,
    brake_plan,
    choose_backup,
    clearance,
    motion_bounds,
    robust_rows_kernel,
)
from auvdmpc.mpc.settings import (
    PAPER_DU_V_MAX,
    PAPER_DU_V_MIN,
    PAPER_U_V_MAX,
    PAPER_U_V_MIN,
    CollisionSettings,
    SingleLoopSettings,
)

NP = 20
BOUNDS = motion_bounds(0.5, PAPER_DU_V_MIN, PAPER_DU_V_MAX, PAPER_U_V_MIN, PAPER_U_V_MAX, 0.7)


def params(**kw: float) -> SafetyParameters:
    base = dict(
        r_s=3.0, tube=0.25, anchor=0.25, heading_anchor=0.01, commitment=0.0, guarantee_leads=1
    )
    base.update(kw)
    return SafetyParameters(**base)  # type: ignore[arg-type]


def _next_velocity(v: np.ndarray, u: np.ndarray) -> np.ndarray:
    """v + du for du = lower + u (upper - lower), u in [0, 1]^5, clipped into (24)."""
    du = BOUNDS.du_min + u * (BOUNDS.du_max - BOUNDS.du_min)
    return np.clip(v + du, BOUNDS.u_min, BOUNDS.u_max)


def _integrate(pose: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Positions y(1..n) of the outer model from ``pose`` under velocities w (n, 5)."""
    out = np.empty((w.shape[0], 3))
    p = pose.copy()
    Ts = BOUNDS.Ts
    for m in range(w.shape[0]):
        th, ps = p[3], p[4]
        v = w[m]
        p[0] += Ts * (
            math.cos(ps) * math.cos(th) * v[0]
            - math.sin(ps) * v[1]
            + math.cos(ps) * math.sin(th) * v[2]
        )
        p[1] += Ts * (
            math.sin(ps) * math.cos(th) * v[0]
            + math.cos(ps) * v[1]
            + math.sin(ps) * math.sin(th) * v[2]
        )
        p[2] += Ts * (-math.sin(th) * v[0] + math.cos(th) * v[2])
        p[3] += Ts * v[3]
        p[4] += Ts * v[4] / math.cos(th)
        out[m] = p[:3]
    return out


def _sequence(rng: np.random.Generator, v0: np.ndarray, n: int, mode: str) -> np.ndarray:
    """n velocities after v0: random increments, or bang-bang (all max / all min)."""
    w = np.empty((n, 5))
    v = v0.copy()
    for m in range(n):
        if mode == "random":
            u = rng.random(5)
        elif mode == "up":
            u = np.ones(5)
        else:
            u = np.zeros(5)
        v = _next_velocity(v, u)
        w[m] = v
    return w


def _chain(
    rng: np.random.Generator, a: int, n: int, p: SafetyParameters, mode_old: str, mode_new: str
):
    """Old plan (stamp s) and the plan the sender holds at s + a, as position sequences
    over samples s+1..s+n, with a re-anchoring (position and attitude) at each period."""
    pose = np.array([0.0, 0.0, 0.0, rng.uniform(-0.1, 0.1), rng.uniform(-np.pi, np.pi)])
    v_prev = np.clip(rng.uniform(-1, 1, 5) * BOUNDS.u_max, BOUNDS.u_min, BOUNDS.u_max)
    first = _next_velocity(v_prev, rng.random(5))
    old = np.vstack([first, _sequence(rng, first, n - 1, mode_old)])
    y_old = _integrate(pose, old)
    # the realised commands: the first move of each plan in between (random), then the
    # plan at s + a; every new plan restarts from the measured pose (re-anchoring)
    real = pose.copy()
    v = first
    real_moves = [first]
    for _ in range(a - 1):
        v = _next_velocity(v, rng.random(5))
        real_moves.append(v)
    new_tail = _sequence(rng, v, n - a, mode_new)
    w = np.vstack([np.array(real_moves), new_tail])
    shift = np.zeros(3)
    att = np.zeros(2)
    y = np.empty((n, 3))
    # integrate period by period, adding the anchor errors at periods s+1..s+a
    p_now = real.copy()
    Ts = BOUNDS.Ts
    for m in range(n):
        if 1 <= m <= a:
            d = rng.normal(size=3)
            shift = d / np.linalg.norm(d) * p.anchor * rng.uniform(0.5, 1.0)
            att = rng.uniform(-0.5, 0.5, 2) * p.heading_anchor
            p_now[:3] += shift
            p_now[3:] += att
        p_now = np.concatenate(
            [
                _integrate(p_now, w[m : m + 1])[0],
                p_now[3:] + Ts * np.array([w[m, 3], w[m, 4] / math.cos(p_now[3])]),
            ]
        )
        y[m] = p_now[:3]
    return y_old, y


@pytest.mark.parametrize("a", [1, 2, 5, 9])
def test_reach_radius_bounds_brute_force(a: int) -> None:
    """Every sampled plan of age a lies within rho(a, l) of the old plan (a <= rho)."""
    p = params()
    model = UncertaintyModel(BOUNDS, p, NP)
    rng = np.random.default_rng(a)
    worst = np.zeros(NP - a)
    for trial in range(120):
        modes = (
            ("random", "random") if trial % 3 else (("up", "down") if trial % 2 else ("down", "up"))
        )
        y_old, y_new = _chain(rng, a, NP, p, *modes)
        for l in range(1, NP - a + 1):
            M = a + l
            gap = float(np.linalg.norm(y_new[M - 1] - y_old[M - 1]))
            rho = model.plan_radius(a, l)
            assert gap <= rho + 1e-9, (a, l, gap, rho)
            worst[l - 1] = max(worst[l - 1], gap / rho)
    # not vacuous: sampled extremes reach a good part of the bound at the first lead (the
    # exact case is test_reach_radius_attained_by_opposite_extremes)
    assert worst[0] > 0.3


def test_reach_radius_attained_by_opposite_extremes() -> None:
    """Opposite bang-bang sequences from a mid-range start reach the bound at sample 2:
    the shared first move, then +du_max against +du_min on u, v, w (no attitude change yet),
    a gap of Ts ||du_max - du_min|| (the radius is exact there, not loose)."""
    model = UncertaintyModel(BOUNDS, params(anchor=0.0, heading_anchor=0.0, tube=0.0), NP)
    pose = np.zeros(5)
    first = np.zeros(5)
    up = np.vstack([first, _next_velocity(first, np.ones(5))])
    down = np.vstack([first, _next_velocity(first, np.zeros(5))])
    gap = np.linalg.norm(_integrate(pose, up)[1] - _integrate(pose, down)[1])
    assert gap == pytest.approx(model.plan_radius(1, 1))
    assert gap == pytest.approx(BOUNDS.Ts * np.linalg.norm((BOUNDS.du_max - BOUNDS.du_min)[:3]))


def test_radius_grows_with_age_and_lead() -> None:
    model = UncertaintyModel(BOUNDS, params(commitment=0.05), NP)
    for a in range(0, 30):
        for l in range(1, NP + 1):
            assert model.plan_radius(a + 1, l) >= model.plan_radius(a, l) - 1e-12
            assert model.plan_radius(a, l + 1) >= model.plan_radius(a, l) - 1e-12
    assert model.plan_radius(200, 1) > model.plan_radius(64, 1)


def test_commitment_balls_nest() -> None:
    """With a commitment, ball(y_fresh, rho(a-1, l)) lies in ball(y_old, rho(a, l)): the
    fresher plan is one link from the older (rho(1, a-1+l) at the older's lead, the link's
    bound) and the radii add exactly: rho(a, l) = rho(a-1, l) + link."""
    p = params(commitment=0.05)
    model = UncertaintyModel(BOUNDS, p, NP)
    for a in range(2, 10):
        for l in range(1, NP - a):
            link = model.plan_radius(1, a - 1 + l)
            assert model.plan_radius(a - 1, l) + link <= model.plan_radius(a, l) + 1e-9


def test_commitment_only_shrinks() -> None:
    free = UncertaintyModel(BOUNDS, params(), NP)
    committed = UncertaintyModel(BOUNDS, params(commitment=0.05), NP)
    for a in range(1, 30):
        for l in range(1, NP + 1):
            assert committed.plan_radius(a, l) <= free.plan_radius(a, l) + 1e-12
    assert committed.plan_radius(9, 1) < 0.5 * free.plan_radius(9, 1)


def test_robust_row_implies_true_distance() -> None:
    """Rows satisfied -> ||p_i - y_hat_j|| >= R; any p_j within the uncertainty of y_hat_j
    and p_i within the tube of its plan are then >= r_s apart."""
    rng = np.random.default_rng(7)
    n_z = 6
    own = rng.normal(size=(NP, 3)) * 3
    others = own[None] + rng.normal(size=(1, NP, 3)) * 3
    gamma = rng.normal(size=(NP, 5, n_z))
    free = own + rng.normal(size=(NP, 3)) * 0.1
    free5 = np.hstack([free, np.zeros((NP, 2))])
    radii = np.full((1, NP), 4.0)
    A = np.empty((NP, n_z))
    lower = np.empty(NP)
    slack_of_row = np.empty(NP, dtype=np.int64)
    count = robust_rows_kernel(own, others, radii, 100.0, free5, gamma, A, lower, slack_of_row)
    assert count == NP
    assert (slack_of_row == 0).all()  # one neighbour: one slack
    # three neighbours, the middle one too far for any row: slacks 0 and 1, in order
    three = np.stack([others[0], others[0] + 1e3, others[0]])
    slack_of_row = np.empty(3 * NP, dtype=np.int64)
    A3, lower3 = np.empty((3 * NP, n_z)), np.empty(3 * NP)
    count = robust_rows_kernel(
        own, three, np.full((3, NP), 4.0), 100.0, free5, gamma, A3, lower3, slack_of_row
    )
    assert count == 2 * NP
    np.testing.assert_array_equal(slack_of_row[:count], np.repeat([0, 1], NP))
    checked = 0
    for _ in range(3000):
        z = rng.normal(size=n_z) * 3
        held = A @ z >= lower  # row l is sample l (one neighbour, every sample near)
        checked += int(held.sum())
        p = free + np.einsum("lyc,c->ly", gamma[:, :3], z)
        dist = np.linalg.norm(p - others[0], axis=1)
        assert np.all(dist[held] >= 4.0 - 1e-9)
    assert checked > 1000
    # the radius split: r_s + 2 eps + rho within R -> real distance >= r_s
    model = UncertaintyModel(BOUNDS, params(), NP)
    R = model.row_radius(1, 1)
    inner = math.sqrt(R**2 - model.chord**2)
    assert inner == pytest.approx(3.0 + 2 * 0.25 + model.plan_radius(1, 2))


def test_chord_margin() -> None:
    """A straight segment of length 2 V Ts with both ends at >= R misses the sphere of the
    inner radius: sampled worst case."""
    model = UncertaintyModel(BOUNDS, params(), NP)
    R = model.row_radius(1, 1)
    inner = math.sqrt(R**2 - model.chord**2)
    L = 2 * model.chord
    # the worst segment: symmetric chord of the sphere of radius R
    half = L / 2
    mid = math.sqrt(R**2 - half**2)
    assert mid >= inner - 1e-12
    rng = np.random.default_rng(3)
    for _ in range(2000):
        d0 = rng.normal(size=3)
        d0 *= R * rng.uniform(1.0, 1.2) / np.linalg.norm(d0)
        step = rng.normal(size=3)
        step *= L * rng.uniform(0, 1) / np.linalg.norm(step)
        d1 = d0 + step
        if np.linalg.norm(d1) < R:
            continue
        t = np.linspace(0, 1, 101)[:, None]
        assert np.linalg.norm(d0 + t * step, axis=1).min() >= inner - 1e-9


def test_brake_plan_bounds_and_rest() -> None:
    v_prev = np.array([1.5, -0.7, 0.9, 0.04, -0.2])
    eta = np.array([1.0, 2.0, -3.0, 0.1, 0.5])
    v = np.empty((NP, 5))
    y = np.empty((NP, 5))
    b = BOUNDS
    brake_plan(eta, v_prev, b.du_min, b.du_max, b.u_min, b.u_max, b.Ts, v, y)
    prev = v_prev
    for m in range(NP):
        du = v[m] - prev
        assert np.all(du >= b.du_min - 1e-12) and np.all(du <= b.du_max + 1e-12)
        assert np.all(v[m] >= b.u_min) and np.all(v[m] <= b.u_max)
        prev = v[m]
    assert np.allclose(v[-1], 0.0)
    assert np.allclose(y[-1], y[-2])  # at rest
    # the positions follow the outer model along the plan
    assert np.allclose(y[:, :3], _integrate(eta, v))


def test_choose_backup() -> None:
    plan = np.zeros((NP, 3))
    others = np.zeros((1, NP, 3))
    others[0, :, 0] = 3.0
    radii = np.full((1, NP), 4.0)
    assert choose_backup(0.0, 1e-3, plan, None, others, radii, 3.0).action is SafetyAction.NONE
    far = plan.copy()
    far[:, 0] = -2.0
    got = choose_backup(0.5, 1e-3, plan, far, others, radii, 3.0)
    assert got.action is SafetyAction.BRAKE and got.brake_clearance > got.qp_clearance
    got = choose_backup(0.5, 1e-3, far, plan, others, radii, 3.0)
    assert got.action is SafetyAction.BEST_EFFORT
    assert clearance(plan, others[:0], radii[:0], 3.0) == math.inf


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="pitch_max"):
        motion_bounds(0.5, PAPER_DU_V_MIN, PAPER_DU_V_MAX, PAPER_U_V_MIN, PAPER_U_V_MAX, 2.0)
    with pytest.raises(ValueError, match="du_min"):
        motion_bounds(0.5, [0.0], PAPER_DU_V_MAX, PAPER_U_V_MIN, PAPER_U_V_MAX, 0.5)
    with pytest.raises(ValueError, match="anchor"):
        UncertaintyModel(BOUNDS, params(anchor=0.5, tube=0.2), NP)
    with pytest.raises(ValueError, match="guarantee_leads"):
        UncertaintyModel(BOUNDS, params(guarantee_leads=0), NP)


def test_layer_radii_match_model() -> None:
    from auvdmpc.mpc.safety import MAX_TABULATED_AGE, SafetyLayer

    model = UncertaintyModel(BOUNDS, params(commitment=0.05), NP)
    layer = SafetyLayer(model, 3.0, 1e-3)
    ages = np.array([1, 3, 9, MAX_TABULATED_AGE + 5])
    bounds = np.array([0.0, 0.2, 0.0, 0.1])
    out = layer.radii_into(np.empty((4, NP)), ages, bounds)
    for o in range(3):
        assert np.allclose(out[o], model.row_radii(int(ages[o]), NP, float(bounds[o])))
    assert np.all(out[3] > out[2])
    # the search covers the reachable radius (a first plan's), never less than the committed
    free = UncertaintyModel(BOUNDS, params(), NP)
    assert layer.widening(1) == pytest.approx(free.row_radius(1, NP) - 3.0)
    assert layer.widening(1) >= model.row_radius(1, NP) - 3.0
    # a first plan (cold) has the reachable radius, the others the committed one
    cold = np.array([True, False, False, False])
    got = layer.radii_into(np.empty((4, NP)), ages, bounds, cold)
    assert np.allclose(got[0], free.row_radii(1, NP, 0.0))
    assert np.allclose(got[1:], out[1:])
    assert np.all(got[0] > out[0])


def _head_on(layer: Any) -> tuple[np.ndarray, ...]:
    """At rest at the origin, heading at a neighbour 12 m ahead at full speed, with a QP
    plan that goes on towards it: (eta, v_prev, qp plan, others, radii of age 1)."""
    eta = np.zeros(5)
    v_prev = np.array([1.5, 0.0, 0.0, 0.0, 0.0])
    qp = np.zeros((NP, 5))
    qp[:, 0] = 0.75 * np.arange(1, NP + 1)
    others = np.zeros((1, NP, 3))
    others[0, :, 0] = 12.0
    radii = layer.radii_into(np.empty((1, NP)), np.array([1]), np.zeros(1))
    return eta, v_prev, qp, others, radii


def test_layer_backup_brakes_when_safer() -> None:
    from auvdmpc.mpc.safety import SafetyLayer

    layer = SafetyLayer(UncertaintyModel(BOUNDS, params(), NP), 3.0, 1e-3)
    eta, v_prev, qp, others, radii = _head_on(layer)
    choice, v, y = layer.backup(0.5, eta, v_prev, qp, others, radii)
    assert choice.action is SafetyAction.BRAKE and v is not None and y is not None
    assert choice.brake_clearance > choice.qp_clearance
    choice, v, y = layer.backup(0.5, eta, None, qp, others, radii)
    assert choice.action is SafetyAction.BEST_EFFORT and v is None
    choice, v, y = layer.backup(0.0, eta, v_prev, qp, others, radii)
    assert choice.action is SafetyAction.NONE


def test_layer_brakes_out_of_the_commitment_and_says_so() -> None:
    """Under a commitment (A4) the safer braking plan is applied either way; where it
    leaves the box it is logged as a breach (BRAKE_UNCOMMITTED), where it keeps it as
    BRAKE (docs/safety.md "When the rows cannot hold")."""
    from auvdmpc.mpc.safety import SafetyLayer, brake_plan, commitment_kept

    model = UncertaintyModel(BOUNDS, params(commitment=0.05), NP)
    layer = SafetyLayer(model, 3.0, 1e-3)
    b = model.bounds
    eta, v_prev, qp, others, radii = _head_on(layer)
    slope = model.commitment_slope
    # previous plan: on at full speed (braking leaves its box); re-anchored at eta
    moving = np.zeros((NP, 5))
    moving[:, 0] = 0.75 * np.arange(0, NP)
    choice, v, y = layer.backup(0.5, eta, v_prev, qp, others, radii, moving)
    assert choice.action is SafetyAction.BRAKE_UNCOMMITTED and v is not None and y is not None
    assert choice.brake_clearance > choice.qp_clearance
    assert not commitment_kept(y, moving, eta, slope)
    # previous plan: the braking plan itself, one period earlier (braking keeps its box)
    v_b, y_b = np.empty((NP, 5)), np.empty((NP, 5))
    brake_plan(eta, v_prev, b.du_min, b.du_max, b.u_min, b.u_max, b.Ts, v_b, y_b)
    braking = np.vstack([eta, y_b[:-1]])
    choice, v, y = layer.backup(0.5, eta, v_prev, qp, others, radii, braking)
    assert choice.action is SafetyAction.BRAKE and v is not None and y is not None
    assert commitment_kept(y, braking, eta, slope)


def test_commitment_rows_hold_for_the_translated_plan() -> None:
    """A decision that reproduces the previous plan translated by the re-anchoring meets
    the rows with zero margin used; moving one sample by more than delta l breaks them."""
    from auvdmpc.mpc.safety import commitment_rows

    rng = np.random.default_rng(5)
    n_z = 3 * (NP - 1)
    gamma = np.zeros((NP, 5, n_z))
    for r in range(NP - 1):
        for c in range(3):
            gamma[r, c, 3 * r + c] = 1.0  # z moves each sample directly
    previous = rng.normal(size=(NP, 5))
    eta = previous[0] + np.array([0.2, -0.1, 0.05, 0.0, 0.0])
    free = rng.normal(size=(NP, 5))
    C, lo, hi = commitment_rows(gamma, free, previous, eta, 0.1)
    z = (previous[1:, :3] + (eta[:3] - previous[0, :3]) - free[: NP - 1, :3]).ravel()
    assert np.all(C @ z >= lo - 1e-12) and np.all(C @ z <= hi + 1e-12)
    lead = np.repeat(np.arange(1, NP), 3)
    assert np.allclose(hi - lo, 2 * 0.1 * lead)  # the box widens with the lead
    z[7] += 0.1 * lead[7] + 0.01
    assert not np.all(C @ z <= hi)


def test_cached_tables_equal_the_direct_computation() -> None:
    """The radius tables are built once per (bounds, assumptions, horizon) and shared: the
    shared table is, bit for bit, what a pass of reach_steps just as long as each (age,
    lead) needs gives, and so are the layer's tables and its cached search widening."""
    from auvdmpc.mpc.safety import MAX_TABULATED_AGE, SafetyLayer, reach_steps

    p = params(commitment=0.05, heading_anchor=0.02, guarantee_leads=3)
    first = UncertaintyModel(BOUNDS, p, NP)
    same = motion_bounds(0.5, PAPER_DU_V_MIN, PAPER_DU_V_MAX, PAPER_U_V_MIN, PAPER_U_V_MAX, 0.7)
    assert UncertaintyModel(same, p, NP)._rho is first._rho  # equal inputs: one table
    free = UncertaintyModel(BOUNDS, p._replace(commitment=0.0), NP)
    assert free._rho is not first._rho
    for model in (first, free):
        for a in (0, 1, 2, 7, MAX_TABULATED_AGE):
            for l in range(NP + 2):
                g = reach_steps(BOUNDS, a + l, NP, a, p.heading_anchor)
                assert model.plan_radius(a, l) == model._plan_radius(a, l, g)
    layer = SafetyLayer(first, 3.0, 1e-3)
    for table, model in ((layer._inner, first), (layer._inner_reach, layer.reach_model)):
        for a in (0, 1, 5, MAX_TABULATED_AGE):
            for l in range(1, NP + 1):
                radius = p.r_s + 2.0 * p.tube + model.plan_radius(a, min(l, 3) + 1)
                assert table[a, l - 1] == radius
    for age, bound in ((1, 0.0), (4, 0.3), (1, 0.0)):
        direct = layer.reach_model.row_radius(age, NP, bound) - p.r_s
        assert layer.widening(age, bound) == direct


def test_plans_apart_leaves_out_only_plans_without_rows() -> None:
    """A plan one period old that plans_apart leaves out at SafetyLayer.reach gives no row
    and no clearance sample (robust_rows on both plans shifted, as the outer loop builds
    them), whatever its declared bound and whether it is a first plan; the reach is the
    largest radius plus the lookahead (tight, so the test leaves out what it can)."""
    from auvdmpc.mpc.core import shift_and_hold
    from auvdmpc.mpc.safety import REACH_MARGIN, SafetyLayer, plans_apart, robust_rows

    layer = SafetyLayer(UncertaintyModel(BOUNDS, params(commitment=0.05), NP), 3.0, 1e-3)
    rng = np.random.default_rng(11)
    n_z = 4
    gamma = rng.normal(size=(NP, 5, n_z))
    free = rng.normal(size=(NP, 5))
    A = np.empty((NP, n_z))
    lower = np.empty(NP)
    left_out = kept = 0
    for _ in range(600):
        prev = np.cumsum(rng.normal(size=(NP, 5)) * 0.5, axis=0)
        direction = rng.normal(size=3)
        shift = direction / np.linalg.norm(direction) * rng.uniform(4.0, 16.0)
        msg = prev + np.hstack([shift, [0.0, 0.0]]) + rng.normal(size=(NP, 5)) * 0.3
        bound = float(rng.choice([0.0, 0.4]))
        cold = np.array([rng.random() < 0.3])
        own = np.empty((NP, 3))
        shift_and_hold(own, prev, 1)
        other = np.empty((1, NP, 3))
        shift_and_hold(other[0], msg, 1)
        ages, bounds = np.array([1]), np.array([bound])
        n, radii = robust_rows(layer, own, other, ages, bounds, free, gamma, A, lower, cold=cold)
        if plans_apart(prev, msg, layer.reach(1, bound)):
            left_out += 1
            assert n == 0
            assert clearance(own, other, radii, layer.lookahead) == math.inf
        else:
            kept += 1
        if cold[0]:  # the first plan's (reachable) radius is the largest
            widest = float(radii.max()) + layer.lookahead + REACH_MARGIN
            assert layer.reach(1, bound) == pytest.approx(widest, abs=1e-9)
    assert left_out > 100 and kept > 100
    # other shapes and non-finite positions are never left out
    assert not plans_apart(np.zeros((NP, 5)), np.full((NP - 1, 5), 1e3), 1.0)
    far = np.full((NP, 5), 1e3)
    far[3, 0] = np.nan
    assert not plans_apart(np.zeros((NP, 5)), far, 1.0)
    assert plans_apart(np.zeros((NP, 5)), np.full((NP, 5), 1e3), 1.0)


def test_anchor_error_is_the_distance_to_the_previous_plan() -> None:
    """The compiled tube check is ||eta[:3] - plan[0, :3]|| (against numpy's norm), on a
    row of a fleet's state array (a view, as the closed loop passes it) or a strided one."""
    from auvdmpc.mpc.safety import anchor_error

    rng = np.random.default_rng(5)
    fleet = rng.normal(size=(4, 5)) * 30.0
    for i in range(4):
        plan = rng.normal(size=(NP, 5)) * 30.0
        expected = float(np.linalg.norm(fleet[i, :3] - plan[0, :3]))
        assert anchor_error(fleet[i], plan) == pytest.approx(expected, rel=1e-15)
        strided = np.asfortranarray(fleet)[i]
        assert anchor_error(strided, plan) == anchor_error(fleet[i].copy(), plan)


def test_velocity_tube_tightens_only_the_robust_single_loop_rows() -> None:
    """Scheme (c)'s velocity rows (24): tightened in the robust form on u, v, w by a
    share of each bound's half-width at lead 1, growing per lead up to its largest value,
    and on q, r by a share; the paper's bounds in the other forms; a share of 1 or more,
    or one that shrinks, is refused by name, in the settings and in a scenario."""
    collision = CollisionSettings(
        velocity_tube=0.25, velocity_tube_growth=0.05, velocity_tube_max=0.4, rate_tube=0.2
    )
    robust = SingleLoopSettings(collision=collision)
    lo, hi = robust.velocity_rows_bounds
    assert lo.shape == hi.shape == (robust.Np, 5)
    # lead l = 1..Np: a share 0.25 + 0.05 (l - 1), at most 0.4 (from lead 4 on)
    share = np.minimum(0.25 + 0.05 * np.arange(robust.Np), 0.4)
    np.testing.assert_allclose(share[:5], [0.25, 0.30, 0.35, 0.40, 0.40])
    half = (np.array(PAPER_U_V_MAX) - np.array(PAPER_U_V_MIN)) / 2  # 1.5, 1, 1, 0.05, 0.2
    tube = np.column_stack([share, share, share, np.full((robust.Np, 2), 0.2)]) * half
    np.testing.assert_allclose(hi[0], [1.5 - 0.375, 0.75, 0.75, 0.04, 0.16])
    np.testing.assert_allclose(hi, np.subtract(PAPER_U_V_MAX, tube))
    np.testing.assert_allclose(lo, np.add(PAPER_U_V_MIN, tube))
    midpoint = SingleLoopSettings(collision=CollisionSettings(form="midpoint"))
    np.testing.assert_array_equal(midpoint.velocity_rows_bounds[1][-1], PAPER_U_V_MAX)
    with pytest.raises(ValueError, match=r"collision\.velocity_tube_max"):
        CollisionSettings(velocity_tube_max=1.0)
    with pytest.raises(ValueError, match=r"collision\.velocity_tube_max"):
        CollisionSettings(velocity_tube=0.3, velocity_tube_max=0.2)
    with pytest.raises(ValueError, match=r"collision\.rate_tube"):
        CollisionSettings(rate_tube=1.0)
    paper = builtin_scenario("paper")
    for field, value in (("velocity_tube_max", 1.0), ("velocity_tube", 0.7), ("rate_tube", 1)):
        with pytest.raises(ScenarioError, match=rf"outer\.collision\.{field}"):
            with_overrides(paper, {f"outer.collision.{field}": value})
    # the shares fit any vehicle's bounds: REMUS 100's sway and heave of +-0.3 m/s
    remus = load_scenario(Path(__file__).parents[1] / "examples" / "remus100.yaml").outer
    narrow = SingleLoopSettings(u_min=remus.u_min, u_max=remus.u_max)
    np.testing.assert_allclose(narrow.velocity_rows_bounds[1][-1], [0.8, 0.12, 0.12, 0.09, 0.18])
