"""AgentConfig's scheme: a Scheme, built from a letter; a wrong one is a clear error."""

from __future__ import annotations

import numpy as np
import pytest

from auvdmpc.agent import Agent, AgentConfig
from auvdmpc.scheme import Scheme


def config(scheme: object) -> AgentConfig:
    return AgentConfig(
        index=0,
        offset=np.zeros(5),
        neighbours=(),
        neighbour_weights=(),
        neighbour_offsets=np.zeros((0, 5)),
        hears_leader=True,
        scheme=scheme,  # type: ignore[arg-type]
    )


@pytest.mark.parametrize("letter", ["a", "b", "c"])
def test_a_letter_becomes_its_scheme(letter: str) -> None:
    cfg = config(letter)
    assert cfg.scheme is Scheme(letter)
    assert cfg.scheme == letter


def test_an_unknown_scheme_names_the_argument_and_the_choices() -> None:
    with pytest.raises(ValueError, match=r"scheme: 'd' is not a scheme; expected one of 'a'"):
        config("d")


@pytest.mark.parametrize(("letter", "missing"), [("a", "outer and an inner"), ("c", "single")])
def test_an_agent_without_its_schemes_controllers_is_refused(letter: str, missing: str) -> None:
    with pytest.raises(ValueError, match=f"scheme '{letter}' needs an? {missing}"):
        Agent(config(letter), observer=None)
