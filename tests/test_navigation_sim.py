"""Navigation in the closed loop: off by default, the agents see the estimate, logs, config."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import auvdmpc
from auvdmpc.config import ScenarioError, with_overrides
from auvdmpc.config.navigation import NavigationConfig
from auvdmpc.navigation import NavigationSettings
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import run_closed_loop, trim
from auvdmpc.sim.navigation import navigation_settings

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "navigation"


def _usbl_dvl(**changes: object) -> auvdmpc.Scenario:
    text = (EXAMPLES / "usbl_dvl.yaml").read_text()
    scenario = auvdmpc.load_scenario(text)
    return scenario.model_copy(update={"duration": 20.0, **changes})


def test_the_section_is_off_by_default_and_its_defaults_are_the_packages() -> None:
    # switched off, its sensor rates are not checked against the plant step (20 Hz is not
    # a whole number of 0.02 s steps)
    assert not auvdmpc.load_scenario("name: x\nplant_step: 0.02\n").navigation.enabled
    paper = auvdmpc.builtin_scenario("paper")
    assert not paper.navigation.enabled
    run = auvdmpc.simulate(paper, duration=2.0)
    assert "eta_hat" not in run.dataset
    assert "mean_nees" not in run.metrics
    assert navigation_settings(NavigationConfig()) == NavigationSettings()


def test_agents_plan_from_the_estimate_and_the_logs_hold_it() -> None:
    scenario = _usbl_dvl()
    setup = build_setup(scenario)
    seen: list[np.ndarray] = []
    agent = setup.agents[1]
    step = agent.step

    def recording(k, eta, nu, *args, **kwargs):  # type: ignore[no-untyped-def]
        seen.append(np.array(eta, dtype=float))
        return step(k, eta, nu, *args, **kwargs)

    agent.step = recording  # type: ignore[method-assign]
    logs = run_closed_loop(setup)
    _, _, a = trim(logs)
    assert logs.complete
    every = round(setup.controller_period / setup.plant_step) // setup.log_every
    starts = a["eta_hat"][::every, 1][: len(seen)]
    np.testing.assert_array_equal(np.array(seen), starts)
    truth = a["eta"][::every, 1][: len(seen)]
    assert not np.allclose(np.array(seen), truth)  # the estimate, not the truth
    err = np.linalg.norm(a["eta_hat"][..., :3] - a["eta"][..., :3], axis=-1)
    bound = np.sqrt(np.sum(a["eta_hat_std"][..., :3] ** 2, axis=-1))
    assert np.all(np.isfinite(bound)) and np.all(bound > 0)
    assert np.mean(err <= 3 * bound) > 0.95
    assert np.all(np.isfinite(a["nav_nees"])) and np.all(a["position_bound"] > 0)


def test_navigation_runs_are_reproducible_and_seeded() -> None:
    one = auvdmpc.simulate(_usbl_dvl(duration=5.0))
    two = auvdmpc.simulate(_usbl_dvl(duration=5.0))
    other = auvdmpc.simulate(_usbl_dvl(duration=5.0, seed=3))
    np.testing.assert_array_equal(one.dataset["eta_hat"].values, two.dataset["eta_hat"].values)
    assert not np.array_equal(one.dataset["eta_hat"].values, other.dataset["eta_hat"].values)
    assert {"rms_navigation_error_m", "mean_nees", "rms_formation_error_settled_m"} <= set(
        one.metrics
    )


@pytest.mark.parametrize(
    ("yaml", "field"),
    [
        ("navigation: {fix: {rate: 1.0, latency: 1.5}}", "navigation.fix.latency"),
        ("navigation: {dvl: {outages: [[50.0, 40.0]]}}", "navigation.dvl.outages"),
        ("navigation: {enabled: true, ahrs: {rate: 3.0}}", "navigation.ahrs.rate"),
        ("navigation: {depth: {dropout_probability: 1.0}}", "navigation.depth.dropout_probability"),
        ("navigation: {filter: {initial_position_std: 0.0}}", "navigation.filter"),
        ("navigation: {dvl: {sigma: -1.0}}", "navigation.dvl.sigma"),
        ("navigation: {gps: {}}", "navigation.gps"),
        (
            "navigation: {enabled: true}\nfaults: {sensing: {position_sigma: 0.5}}",
            "navigation.enabled",
        ),
    ],
)
def test_bad_navigation_fields_are_named(yaml: str, field: str) -> None:
    with pytest.raises(ScenarioError) as info:
        auvdmpc.load_scenario(f"name: bad\n{yaml}\n")
    assert field in str(info.value)


def test_the_position_bound_widens_the_collision_rows() -> None:
    from auvdmpc.mpc.settings import CollisionSettings
    from auvdmpc.mpc.terms import collision_rows

    rng = np.random.default_rng(0)
    own = rng.normal(size=(4, 3))
    others = own[None] + rng.normal(scale=0.5, size=(2, 4, 3))
    free = rng.normal(size=(4, 5))
    gamma = rng.normal(size=(4, 5, 6))
    settings = CollisionSettings()
    A0, lo0 = collision_rows(own, others, free, gamma, settings)
    A1, lo1 = collision_rows(own, others, free, gamma, settings, 0.37)
    assert lo0.size > 0
    np.testing.assert_array_equal(A1, A0)
    np.testing.assert_allclose(lo1 - lo0, 0.37, rtol=0, atol=1e-12)
    # in closed loop every agent's outer loop carries its logged bound (plus the base)
    setup = build_setup(_usbl_dvl(duration=2.0))
    logs = run_closed_loop(setup)
    _, _, a = trim(logs)
    col = auvdmpc.builtin_scenario("paper").outer.collision
    base = 0.5 * col.r_s + col.margin if col.form == "midpoint" else col.r_s
    last_bound = a["position_bound"][-2]  # set before the last period's solve
    for agent, bound in zip(setup.agents, last_bound, strict=True):
        assert agent.outer is not None
        assert agent.outer._prediction_data.threshold == pytest.approx(base + bound)
        assert agent.outer._position_margin == pytest.approx(bound)


def test_the_own_position_bound_widens_the_robust_rows_as_a_declared_bound() -> None:
    """Robust form (docs/safety.md): the own bound m enters every radius as a sender's
    declared bound m would, so R grows by more than 0 and at most m (a chord in quadrature)."""
    from auvdmpc.mpc.safety import robust_rows

    robust = {"outer.collision.form": "robust"}  # the default; explicit for the test
    setup = build_setup(with_overrides(auvdmpc.builtin_scenario("paper"), robust))
    layer = setup.agents[0].outer.safety if setup.agents[0].outer is not None else None
    assert layer is not None
    rng = np.random.default_rng(1)
    Np = layer.model.horizon
    own = rng.normal(size=(Np, 3))
    others = own[None] + rng.normal(scale=0.5, size=(2, Np, 3))
    free = rng.normal(size=(Np, 5))
    gamma = rng.normal(size=(Np, 5, 6))
    ages = np.array([1, 3])

    def rows(bounds: np.ndarray, margin: float) -> tuple[int, np.ndarray, np.ndarray]:
        A, lower = np.empty((2 * Np, 6)), np.empty(2 * Np)
        n, radii = robust_rows(layer, own, others, ages, bounds, free, gamma, A, lower, margin)
        return n, radii, lower[:n]

    n0, r0, _ = rows(np.zeros(2), 0.0)
    n1, r1, lo1 = rows(np.zeros(2), 0.4)
    n2, r2, lo2 = rows(np.full(2, 0.4), 0.0)
    np.testing.assert_array_equal(r1, r2)
    np.testing.assert_array_equal(lo1, lo2)
    assert n1 == n2 >= n0 > 0
    assert np.all(r1 > r0) and np.all(r1 <= r0 + 0.4 + 1e-12)


def test_the_navigation_examples_and_the_sweep_load() -> None:
    from auvdmpc.config.sweep import load_sweep

    dvl = auvdmpc.load_scenario(EXAMPLES / "usbl_dvl.yaml")
    dropout = auvdmpc.load_scenario(EXAMPLES / "usbl_dropout.yaml")
    assert dvl.navigation.enabled and dropout.navigation.enabled
    assert dvl.navigation.fix is not None and dvl.navigation.fix.sigma == 0.5
    assert dvl.navigation.dvl is not None and dvl.navigation.dvl.sigma == 0.01
    assert dropout.navigation.fix is not None
    assert [tuple(w) for w in dropout.navigation.fix.outages] == [(200.0, 260.0)]
    sweep = load_sweep(EXAMPLES.parent / "sweeps" / "navigation_usbl_noise.yaml")
    sigmas = {run.overrides()["navigation.fix.sigma"] for run in sweep.runs}
    assert sigmas == {0.1, 0.5, 1.0, 2.0}
