"""Scenario models and loader: the paper's values, defaults, round trips, overrides, errors."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from pydantic import BaseModel, ValidationError

from auvdmpc.config import (
    InnerConfig,
    Scenario,
    ScenarioError,
    builtin_scenario,
    builtin_scenario_names,
    builtin_scenario_text,
    load_scenario,
    ring_adjacency,
    run_memory_bytes,
    scenario_to_dict,
    scenario_to_yaml,
    with_overrides,
)
from auvdmpc.config.scenario import MAX_PLACEMENT_DENSITY, MEMORY_LIMIT_BYTES
from auvdmpc.formation import CommunicationGraph

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs" / "scenario.md"

RICH_SCENARIO = """
name: rich
seed: 11
duration: 30.0
controller_period: 0.4
plant_step: 0.02
vehicle:
  preset: remus100
  overrides: {quadratic_damping: [2.0, 130.0, 130.0, 180.0, 90.0], munk_moment: true}
uncertainty: {kind: random, random_relative: 0.1}
disturbance:
  paper_gain: 2.0
  current: {kind: gauss_markov, velocity: [0.1, -0.2, 0.0], time_constant: 30.0}
  sensor_noise: {position_sigma: 0.5}
reference:
  kind: waypoints
  waypoints:
    points: [[0, 0, -5], [100, 0, -5], [100, 100, -10]]
    speed: 0.8
    corner_radius: 10.0
formation:
  kind: explicit
  n_auv: 3
  offsets: [[0, 0, 0], [-8, 8, 0], [-8, -8, 0]]
topology:
  adjacency: [[0, 1, 1], [1, 0, 0], [1, 0, 0]]
  hears_leader: [true, false, false]
  exchanges_per_step: 1
initial:
  kind: explicit
  eta: [[0, 0, -5, 0, 0], [-10, 10, -5, 0, 0.5], [-10, -10, -5, 0.1, -0.5]]
  nu: [[0.5, 0, 0, 0, 0], [0.5, 0, 0, 0, 0], [0.5, 0, 0, 0, 0]]
scheme: b
observer: {kind: eso, compare: [fteso]}
outer: {Np: 15, Nc: 15, laguerre: null, constraint_samples: 5, jacobian: frozen}
inner:
  laguerre: {a: [0.0, 0.0, 0.0, 0.0, 0.0], M: [5, 5, 5, 5, 5]}
  terminal: {enabled: true, penalty: 100.0}
solver: {backend: "qpsolvers:quadprog", tolerance: 1.0e-8}
output: {log_every: 5, compare_observers: false}
faults:
  comm:
    loss_probability: 0.1
    burst_length: 3
    delay_periods: 1
    link_down: [{from: 1, to: 2, at: 10.0}, {from: 0, to: 1, at: 20.0}]
  sensing: {position_sigma: 1.0, dropout: {start: 5.0, end: 8.0}}
  actuation:
    degrade: [{auv: 2, dof: 4, fraction: 0.25, at: 12.0, controller_told: true}]
    stop: [{auv: 3, at: 25.0}]
  numerical:
    fail_qp_at: [{auv: 1, period: 10}]
"""


def _leaves(value: Any, path: str = "") -> list[tuple[str, Any]]:
    """(dotted path, value) of every scalar in a dumped scenario."""
    if isinstance(value, dict):
        found: list[tuple[str, Any]] = []
        for key, item in value.items():
            found.extend(_leaves(item, f"{path}.{key}" if path else key))
        return found
    if isinstance(value, list):
        found = []
        for k, item in enumerate(value):
            found.extend(_leaves(item, f"{path}[{k}]"))
        return found
    return [(path, value)]


def _field_paths(model: type[BaseModel], prefix: str = "") -> list[str]:
    """Dotted path of every field of a model, sections included, by YAML key."""
    paths = []
    for name, info in model.model_fields.items():
        key = info.alias or name
        path = f"{prefix}.{key}" if prefix else key
        paths.append(path)
        for arg in _nested_models(info.annotation):
            paths.extend(_field_paths(arg, path))
    return paths


def _nested_models(annotation: Any) -> list[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found = []
    for arg in getattr(annotation, "__args__", ()):
        found.extend(_nested_models(arg))
    return found


# -- the shipped scenarios -----------------------------------------------------------------
def test_builtin_names() -> None:
    assert builtin_scenario_names() == ("paper", "paper-literal")


def test_paper_scenario_is_section_4_and_table_1() -> None:
    s = builtin_scenario("paper")
    # Table 1 and Section 4 of Zhang et al. (2023), typed from the paper.
    assert (s.controller_period, s.duration) == (0.5, 600.0)
    assert (s.outer.Np, s.outer.Nc, s.inner.Np, s.inner.Nc) == (20, 8, 10, 5)
    assert s.outer.Q_f == (100.0,) * 5
    assert s.outer.Q_n == (100.0, 100.0, 100.0, 10.0, 10.0)
    assert s.outer.R == (0.01,) * 5
    assert s.inner.Q == (10.0,) * 5
    assert s.observer.alpha1 == 0.75
    assert s.observer.beta1 == (20.0, 20.0, 20.0, 10.0, 10.0)
    assert s.observer.beta2 == s.observer.beta3 == (160.0, 160.0, 160.0, 80.0, 80.0)
    for loop in (s.outer, s.inner):
        assert loop.laguerre is not None
        assert loop.laguerre.a == (0.7,) * 5 and loop.laguerre.M == (3,) * 5
    assert s.outer.du_max == tuple(-v for v in s.outer.du_min) == (0.2, 0.1, 0.2, 0.05, 0.05)
    assert s.outer.u_max == tuple(-v for v in s.outer.u_min) == (1.5, 1.0, 1.0, 0.05, 0.2)
    assert s.inner.du_max == tuple(-v for v in s.inner.du_min) == (50.0, 50.0, 100.0, 5.0, 5.0)
    assert s.inner.tau_min == (-200.0, -500.0, -500.0, -7.0, -10.0)
    assert s.inner.tau_max == (300.0, 500.0, 500.0, 7.0, 10.0)
    assert (s.outer.collision.r_s, s.outer.collision.r_d) == (3.0, 6.0)
    assert (s.uncertainty.kind, s.uncertainty.scale) == ("scale", 0.8)
    # Eq. (66): x = 30 cos(0.005 pi t), y = 30 sin(0.005 pi t), z = -0.05 t - 3.
    helix = s.reference.helix
    assert (helix.radius, helix.z0, helix.z_rate) == (30.0, -3.0, -0.05)
    assert helix.omega == pytest.approx(0.005 * math.pi, rel=1e-15)
    assert (s.initial.x, s.initial.y, s.initial.z) == ((10.0, 40.0), (0.0, 30.0), (-10.0, 0.0))
    assert s.initial.theta == pytest.approx((-math.pi / 18, math.pi / 18), rel=1e-15)
    assert s.initial.psi == pytest.approx((0.0, math.pi), rel=1e-15)
    # docs/decisions.md "Inner loop": R_i2 = 1e-4 in the default, not Table 1's 0.1.
    assert s.inner.R == (1e-4,) * 5
    # docs/decisions.md "Communication": a_21 = a_32 = a_43 = a_14 = 1, everyone hears the leader.
    edges = {
        (i + 1, j + 1) for i, row in enumerate(s.topology.adjacency) for j, a in enumerate(row) if a
    }
    assert edges == {(2, 1), (3, 2), (4, 3), (1, 4)}
    assert s.topology.hears_leader == (True,) * 4
    assert (s.formation.kind, s.n_auv, s.scheme) == ("diamond", 4, "a")
    assert s.steps_per_period == 50 and s.n_periods == 1200


def test_paper_literal_differs_only_in_inner_r_and_the_collision_form() -> None:
    paper = dict(_leaves(scenario_to_dict(builtin_scenario("paper"))))
    literal = dict(_leaves(scenario_to_dict(builtin_scenario("paper-literal"))))
    assert paper.keys() == literal.keys()
    differing = {path for path in paper if paper[path] != literal[path]}
    # paper-literal keeps the nominal (midpoint) rows; paper has the robust default
    # (docs/safety.md)
    expected = {"name", "outer.collision.form"} | {f"inner.R[{p}]" for p in range(5)}
    assert differing == expected
    assert builtin_scenario("paper-literal").inner.R == (0.1,) * 5
    assert builtin_scenario("paper-literal").outer.collision.form == "midpoint"
    assert builtin_scenario("paper").outer.collision.form == "robust"
    assert "Inner loop" in builtin_scenario_text("paper-literal").split("name:")[0]


def test_omitted_fields_take_the_paper_values() -> None:
    assert load_scenario("name: paper") == builtin_scenario("paper")
    minimal = load_scenario("name: mine")
    assert minimal == builtin_scenario("paper").model_copy(update={"name": "mine"})


def test_model_defaults_are_the_paper_values() -> None:
    assert Scenario.model_validate({"name": "paper"}) == builtin_scenario("paper")
    assert InnerConfig() == builtin_scenario("paper").inner


# -- round trips ---------------------------------------------------------------------------
@pytest.mark.parametrize("text", ["paper", "paper-literal", RICH_SCENARIO])
def test_yaml_round_trip(text: str) -> None:
    scenario = builtin_scenario(text) if text in builtin_scenario_names() else load_scenario(text)
    yaml_text = scenario_to_yaml(scenario)
    again = load_scenario(yaml_text)
    assert again == scenario
    assert scenario_to_yaml(again) == yaml_text


SCENARIO_FILES = sorted(Path(__file__).resolve().parents[1].glob("examples/**/*.yaml"))


@pytest.mark.parametrize(
    "source", ["paper", *SCENARIO_FILES], ids=["paper", *(p.name for p in SCENARIO_FILES)]
)
def test_scenario_yaml_is_the_python_emitters_text(source: str | Path) -> None:
    # scenario_to_yaml uses libyaml's emitter when PyYAML has it: the text must be what the
    # pure-Python emitter writes (results written either way are the same bytes)
    try:
        scenario = builtin_scenario("paper") if source == "paper" else load_scenario(source)
    except ScenarioError:
        pytest.skip(f"{source}: not a scenario file")
    body = yaml.safe_dump(
        scenario_to_dict(scenario),
        sort_keys=False,
        default_flow_style=None,
        allow_unicode=True,
        width=100,
    )
    assert scenario_to_yaml(scenario).endswith(body)


def test_rich_scenario_values() -> None:
    s = load_scenario(RICH_SCENARIO)
    params = s.vehicle.parameters()
    assert params.name == "remus100" and params.munk_moment is True
    assert params.quadratic_damping == (2.0, 130.0, 130.0, 180.0, 90.0)
    assert s.faults.comm.link_down[0].from_ == 1 and s.faults.comm.link_down[1].from_ == 0
    assert s.faults.actuation.degrade[0].dof == 4
    assert s.n_observers == 1  # compare_observers is false
    assert s.steps_per_period == 20 and s.n_periods == 75


def test_faults_are_off_by_default() -> None:
    faults = builtin_scenario("paper").faults
    assert faults.comm.loss_probability == 0 and faults.comm.delay_periods == 0
    assert faults.comm.link_down == () and faults.sensing.dropout is None
    assert faults.sensing.position_sigma == faults.sensing.velocity_sigma == 0
    assert faults.actuation.degrade == faults.actuation.stop == ()
    assert faults.numerical.fail_qp_at == ()


def test_scenario_is_immutable() -> None:
    s = builtin_scenario("paper")
    with pytest.raises(ValidationError):
        s.seed = 3  # type: ignore[misc]
    with pytest.raises(ValidationError):
        s.outer.Np = 3  # type: ignore[misc]


def test_yaml_12_exponent_floats() -> None:
    s = load_scenario("name: x\nouter: {collision: {penalty: 1e7}}\nsolver: {tolerance: 1e-8}")
    assert s.outer.collision.penalty == 1e7 and s.solver.tolerance == 1e-8


# -- default topology ----------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 9])
def test_default_topology_is_the_ring(n: int) -> None:
    kind = "diamond" if n == 4 else "line"
    s = load_scenario(f"name: x\nformation: {{kind: {kind}, n_auv: {n}}}")
    adjacency = np.array(s.topology.adjacency)
    assert adjacency.shape == (n, n) and np.all(np.diag(adjacency) == 0)
    expected = np.zeros((n, n), dtype=int)
    if n > 1:
        expected[np.arange(n), (np.arange(n) - 1) % n] = 1  # i hears i - 1
    np.testing.assert_array_equal(adjacency, expected)
    assert s.topology.hears_leader == (True,) * n
    assert np.array_equal(s.topology.graph().adjacency, expected)
    assert ring_adjacency(n) == s.topology.adjacency


def test_partial_topology_keeps_the_default_graph() -> None:
    s = load_scenario("name: x\ntopology: {exchanges_per_step: 1}")
    assert s.topology.exchanges_per_step == 1
    assert s.topology.adjacency == builtin_scenario("paper").topology.adjacency


def test_unreachable_auvs_are_named() -> None:
    text = (
        "name: x\nformation: {kind: line, n_auv: 5}\ntopology:\n  adjacency: "
        "[[0,0,0,0,0],[1,0,0,0,0],[0,0,0,0,0],[0,0,1,0,0],[0,0,0,1,0]]\n"
        "  hears_leader: [true, false, false, false, false]"
    )
    with pytest.raises(ScenarioError, match=r"\[3, 4, 5\]") as info:
        load_scenario(text)
    assert info.value.field == "topology"
    # Independent check of the same graph with the formation module.
    with pytest.raises(ValueError, match="cannot be reached"):
        CommunicationGraph(
            [[0, 0, 0, 0, 0], [1, 0, 0, 0, 0], [0, 0, 0, 0, 0], [0, 0, 1, 0, 0], [0, 0, 0, 1, 0]],
            [True, False, False, False, False],
        )


# -- overrides -----------------------------------------------------------------------------
def test_overrides_replace_fields_and_leave_the_base_alone() -> None:
    base = builtin_scenario("paper")
    before = scenario_to_yaml(base)
    new = with_overrides(
        base,
        {
            "outer.Nc": np.int64(5),
            "outer.Q_f[0]": np.float64(50.0),
            "outer.collision.r_s": 2.5,
            "scheme": "b",
            "inner.R": np.full(5, 1e-3),
        },
    )
    assert new.outer.Nc == 5 and new.outer.Q_f == (50.0, 100.0, 100.0, 100.0, 100.0)
    assert new.outer.collision.r_s == 2.5 and new.scheme == "b"
    assert new.inner.R == (1e-3,) * 5
    assert scenario_to_yaml(base) == before
    changed = {
        path
        for (path, a), (_, b) in zip(
            _leaves(scenario_to_dict(base)), _leaves(scenario_to_dict(new)), strict=True
        )
        if a != b
    }
    assert changed == {"outer.Nc", "outer.Q_f[0]", "outer.collision.r_s", "scheme"} | {
        f"inner.R[{p}]" for p in range(5)
    }


def test_overrides_of_fleet_size_redefault_the_ring() -> None:
    new = with_overrides(
        builtin_scenario("paper"), {"formation.kind": "circle", "formation.n_auv": 7}
    )
    assert new.n_auv == 7 and new.topology.adjacency == ring_adjacency(7)


def test_overrides_keep_an_explicit_graph() -> None:
    base = load_scenario(RICH_SCENARIO)
    with pytest.raises(ScenarioError) as info:
        with_overrides(
            base,
            {
                "formation.kind": "line",
                "formation.offsets": None,
                "formation.n_auv": 4,
                "initial.kind": "random",
                "initial.eta": None,
                "initial.nu": None,
            },
        )
    assert info.value.field == "topology.adjacency"


def test_overrides_create_a_nulled_section() -> None:
    base = load_scenario(RICH_SCENARIO)
    assert base.outer.laguerre is None
    new = with_overrides(base, {"outer.laguerre.a": [0.5] * 5, "outer.laguerre.M": [2] * 5})
    assert new.outer.laguerre is not None and new.outer.laguerre.M == (2,) * 5


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"outer.Nc": 40}, "outer.Nc"),
        ({"outer.Q_f[7]": 1.0}, "outer.Q_f"),
        ({"outr.Nc": 4}, "outr"),
        ({"outer..Nc": 4}, None),
        ({"seed.x": 4}, "seed"),
        ({"faults.comm.link_down[0].at": 4.0}, "faults.comm.link_down"),
    ],
)
def test_bad_overrides(overrides: dict[str, object], field: str | None) -> None:
    with pytest.raises(ScenarioError) as info:
        with_overrides(builtin_scenario("paper"), overrides)
    assert info.value.field == field
    assert info.value.source == "overrides"


# -- every number finite -------------------------------------------------------------------
def _float_leaves() -> list[str]:
    data = scenario_to_dict(load_scenario(RICH_SCENARIO))
    return [path for path, value in _leaves(data) if isinstance(value, float)]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_every_float_rejects_nan_and_inf(bad: float) -> None:
    base = load_scenario(RICH_SCENARIO)
    paths = _float_leaves()
    assert len(paths) > 100
    for path in paths:
        with pytest.raises(ScenarioError) as info:
            with_overrides(base, {path: bad})
        assert info.value.field == path, (path, str(info.value))
        assert "finite" in str(info.value)


# -- memory --------------------------------------------------------------------------------
def test_memory_estimate_counts_the_result_schema() -> None:
    """Sizes of the docs/results.md variables built with numpy for a small run."""
    n, duration, ts, dt, log_every, n_obs = 6, 20.0, 0.5, 0.01, 10, 3
    n_time = round(duration / (dt * log_every)) + 1
    n_period = round(duration / ts)
    per_time = [np.zeros((n_time, n, 5)) for _ in range(7)]  # eta nu tau tau_d hat des v_cmd
    per_time += [np.zeros((n_obs, n_time, n, 5)), np.zeros((n_time, 5))]
    per_period = [np.zeros((n_period, n, 2)) for _ in range(4)]  # qp time/iter/status/active
    per_period += [np.zeros((n_period, n)) for _ in range(3)]  # slack, controller time, n_ca
    result = sum(a.nbytes for a in per_time + per_period)
    pairwise = 6 * 8 * n * n
    assert run_memory_bytes(n, duration, ts, dt, log_every, n_obs) == result + pairwise


def test_memory_limit_boundary() -> None:
    def scenario(n: int) -> str:
        return (
            f"name: x\nformation: {{kind: grid, n_auv: {n}}}\noutput: {{log_every: 1}}\n"
            "initial: {x: [0, 3000], y: [0, 3000]}"
        )

    per_auv = run_memory_bytes(2, 600, 0.5, 0.01, 1, 3) - run_memory_bytes(1, 600, 0.5, 0.01, 1, 3)
    n_max = MEMORY_LIMIT_BYTES // per_auv
    while run_memory_bytes(n_max + 1, 600, 0.5, 0.01, 1, 3) <= MEMORY_LIMIT_BYTES:
        n_max += 1
    while run_memory_bytes(n_max, 600, 0.5, 0.01, 1, 3) > MEMORY_LIMIT_BYTES:
        n_max -= 1
    assert load_scenario(scenario(n_max)).memory_bytes() <= MEMORY_LIMIT_BYTES
    with pytest.raises(ScenarioError) as info:
        load_scenario(scenario(n_max + 1))
    need = run_memory_bytes(n_max + 1, 600, 0.5, 0.01, 1, 3)
    assert info.value.field == "formation.n_auv"
    assert f"{need / 1e9:.3g} GB" in str(info.value)


@pytest.mark.parametrize("box", [(20.0, 20.0, 20.0), (10.0, 10.0, 5.0), (50.0, 50.0, 0.0)])
def test_random_placement_density_limit(box: tuple[float, float, float]) -> None:
    """At the accepted density, random sequential placement (the simulator's redraw rule,
    docs/decisions.md 'Simulation') fills the box quickly; twice as many AUVs are rejected."""
    rng = np.random.default_rng(1)
    d = 4.0
    volume = math.prod(side + d for side in box)
    n = int(MAX_PLACEMENT_DENSITY * volume / (math.pi / 6 * d**3))
    placed = np.empty((n, 3))
    count, draws = 0, 0
    while count < n and draws < 100 * n:
        draws += 1
        p = rng.uniform(0.0, 1.0, 3) * np.array(box)
        if count == 0 or np.min(np.linalg.norm(placed[:count] - p, axis=1)) >= d:
            placed[count] = p
            count += 1
    assert count == n
    ranges = f"x: [0, {box[0]}], y: [0, {box[1]}], z: [0, {box[2]}]"
    text = f"name: x\nformation: {{kind: grid, n_auv: {n}}}\ninitial: {{{ranges}}}"
    assert load_scenario(text).n_auv == n
    with pytest.raises(ScenarioError) as info:
        load_scenario(text.replace(f"n_auv: {n}", f"n_auv: {2 * n}"))
    assert info.value.field == "initial.min_separation"


# -- messages ------------------------------------------------------------------------------
def test_unknown_key_without_close_match_lists_the_valid_keys() -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("name: x\nsolver: {zzzzzz: 1}")
    assert "valid keys: backend, max_iterations, tolerance" in str(info.value)


def test_all_problems_are_named() -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("name: x\nduration: -1\nouter: {R: [0, 1, 1, 1, 1]}\nseed: 1.5")
    message = str(info.value)
    # The first problem in the order of the file format, then the paths of the others.
    assert message.startswith("seed: input should be a valid integer (got 1.5)")
    assert message.endswith("(also invalid: duration, outer.R[0])")


def test_alias_bomb_is_rejected() -> None:
    levels = ["a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    for k in range(1, 8):
        prev = chr(ord("a") + k - 1)
        levels.append(f"{chr(ord('a') + k)}: &{chr(ord('a') + k)} [{', '.join(['*' + prev] * 10)}]")
    with pytest.raises(ScenarioError, match="expands to more than"):
        load_scenario("\n".join(levels))


def test_text_versus_path() -> None:
    path = REPO / "src" / "auvdmpc" / "config" / "scenarios" / "paper.yaml"
    assert load_scenario(path) == load_scenario(str(path)) == builtin_scenario("paper")
    with pytest.raises(FileNotFoundError):
        load_scenario("no-such-scenario.yaml")
    with pytest.raises(ScenarioError, match=r"pathlib\.Path"):
        load_scenario("no-such-scenario")


def test_laguerre_only_in_scheme_a() -> None:
    s = builtin_scenario("paper")
    assert s.laguerre_for("outer") == s.outer.laguerre and s.laguerre_for("inner") is not None
    b = with_overrides(s, {"scheme": "b"})
    assert b.laguerre_for("outer") is None and b.laguerre_for("inner") is None
    assert b.outer.laguerre == s.outer.laguerre  # kept in the file, ignored by scheme b


# -- documentation -------------------------------------------------------------------------
def test_every_field_has_a_description() -> None:
    def models(model: type[BaseModel]) -> list[type[BaseModel]]:
        found = [model]
        for info in model.model_fields.values():
            for nested in _nested_models(info.annotation):
                found.extend(models(nested))
        return found

    for model in models(Scenario):
        for name, info in model.model_fields.items():
            assert info.description, f"{model.__name__}.{name}"


def test_every_field_is_documented() -> None:
    text = DOCS.read_text(encoding="utf-8")
    documented = set(re.findall(r"`([A-Za-z_][\w.]*)`", text))
    missing = [path for path in _field_paths(Scenario) if path not in documented]
    assert not missing
