"""Every shipped example validates and runs; an agent holds no simulator state."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from auvdmpc.agent import Agent
from auvdmpc.config import load_scenario, parse_scenario
from auvdmpc.experiments.runner import simulate
from auvdmpc.network import PlanExchange
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.plant import Plant

EXAMPLES = sorted(Path(__file__).resolve().parents[1].glob("examples/*.yaml"))


def test_examples_exist() -> None:
    assert len(EXAMPLES) >= 3


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_example_runs_and_holds_bounds(path: Path) -> None:
    scenario = load_scenario(path)
    run = simulate(scenario, duration=4.0)
    assert run.complete, run.metrics["reason"]
    m = run.metrics
    assert m["max_tau_violation"] == 0.0
    assert m["max_velocity_violation"] == 0.0
    tau = run.dataset["tau"].values
    assert np.all(tau <= np.array(scenario.inner.tau_max) + 1e-9)
    assert np.all(tau >= np.array(scenario.inner.tau_min) - 1e-9)


def _reachable_types(obj: object, seen: set[int], depth: int = 0) -> set[type]:
    """Types of every object reachable through attributes (not through numpy arrays)."""
    if id(obj) in seen or depth > 6 or isinstance(obj, np.ndarray | str | bytes | int | float):
        return set()
    seen.add(id(obj))
    found = {type(obj)}
    children: list[object] = []
    if isinstance(obj, dict):
        children = list(obj.values())
    elif isinstance(obj, list | tuple | set):
        children = list(obj)
    else:
        for name in getattr(obj, "__slots__", ()):
            if hasattr(obj, name):
                children.append(getattr(obj, name))
        children += list(getattr(obj, "__dict__", {}).values())
    for child in children:
        found |= _reachable_types(child, seen, depth + 1)
    return found


def test_agents_hold_no_plant_network_or_other_agent() -> None:
    """The controllers share nothing but messages (docs/architecture.md, Figure 2)."""
    scenario = parse_scenario("name: iso\nduration: 2.0")
    setup = build_setup(scenario)
    for agent in setup.agents:
        types = _reachable_types(agent.__dict__, set())
        assert Plant not in types
        assert PlanExchange not in types
        assert Agent not in types  # no reference to itself or to another agent
