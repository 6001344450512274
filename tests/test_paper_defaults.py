"""The paper's defaults are written three times: the controllers' settings
(``auvdmpc.mpc.settings``), the scenario schema's field defaults (``auvdmpc.config``) and
``config/scenarios/paper.yaml``. These tests pin the three to each other, field by field, so
that a change to one of them fails until the others follow (docs/decisions.md
"Orchestration and typed seams")."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest
import yaml

from auvdmpc.config import Scenario, builtin_scenario
from auvdmpc.mpc import InnerLoopSettings, OuterLoopSettings, SingleLoopSettings
from auvdmpc.scheme import Scheme
from auvdmpc.sim.build import controller_settings

PAPER_YAML = Path(__file__).resolve().parents[1] / "src/auvdmpc/config/scenarios/paper.yaml"

#: Settings fields whose default differs from the paper scenario on purpose: the settings
#: leave the Laguerre parameterisation off, the scenario switches it on for scheme (a).
INTENDED = {
    (Scheme.A, "OuterLoopSettings", "laguerre"),
    (Scheme.A, "InnerLoopSettings", "laguerre"),
}


def _leaves(value: Any, path: str = "") -> dict[str, Any]:
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        for key, item in value.items():
            out.update(_leaves(item, f"{path}.{key}" if path else str(key)))
        return out
    return {path: value}


def test_schema_defaults_equal_paper_yaml_field_by_field() -> None:
    defaults = _leaves(Scenario.model_validate({"name": "paper"}).model_dump())
    from_file = _leaves(builtin_scenario("paper").model_dump())
    assert defaults.keys() == from_file.keys()
    differing = {k: (defaults[k], from_file[k]) for k in defaults if defaults[k] != from_file[k]}
    assert not differing
    # every value the file writes is checked (an omitted one is the default by definition)
    written = _leaves(yaml.safe_load(PAPER_YAML.read_text(encoding="utf-8")))
    assert {k for k in written if k in from_file} >= {"outer.Np", "inner.Q", "observer.beta1"}


@pytest.mark.parametrize("scheme", list(Scheme))
def test_controller_settings_defaults_equal_the_paper_scenario(scheme: Scheme) -> None:
    outer, inner = controller_settings(builtin_scenario("paper"), scheme)
    pairs: list[tuple[Any, Any]] = (
        [(OuterLoopSettings(), outer), (InnerLoopSettings(), inner)]
        if scheme.dual_loop
        else [(SingleLoopSettings(), outer)]
    )
    differing = []
    for default, built in pairs:
        assert type(default) is type(built)
        for f in dataclasses.fields(default):
            key = (scheme, type(default).__name__, f.name)
            if getattr(default, f.name) != getattr(built, f.name) and key not in INTENDED:
                differing.append((key, getattr(default, f.name), getattr(built, f.name)))
    assert not differing


def test_the_intended_difference_is_the_laguerre_of_scheme_a() -> None:
    outer, inner = controller_settings(builtin_scenario("paper"), Scheme.A)
    assert OuterLoopSettings().laguerre is None and InnerLoopSettings().laguerre is None
    assert outer.laguerre is not None and inner is not None and inner.laguerre is not None
    assert outer.laguerre.a == (0.7,) * 5 and outer.laguerre.M == (3,) * 5


def test_constraint_sample_count_becomes_evenly_spread_indices() -> None:
    """The scenario's ``constraint_samples`` is a count; the settings get indices."""
    from auvdmpc.sim.build import constraint_sample_indices

    assert constraint_sample_indices(None, 20) is None
    assert constraint_sample_indices(20, 20) is None  # every sample
    idx = constraint_sample_indices(5, 20)
    assert idx is not None and len(idx) == 5 and idx[0] == 0 and idx[-1] == 19
    assert list(idx) == sorted(set(idx))
