"""The README is the front door: its commands and its API example must be the real ones."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_exactly_two_setup_commands_and_ci_runs_the_test_one() -> None:
    commands = [b.strip() for b in _blocks("sh")]
    assert len(commands) == 2
    assert all("\n" not in c for c in commands)
    assert "auvdmpc reproduce" in commands[0]
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert commands[1] in ci.splitlines()


def test_api_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (code,) = _blocks("python")
    monkeypatch.chdir(tmp_path)
    exec(compile(code.replace("duration=120.0", "duration=4.0"), "README.md", "exec"), {})
    assert (tmp_path / "results" / "helix" / "result.nc").exists()


def test_yaml_example_is_a_valid_scenario() -> None:
    from auvdmpc.config import parse_scenario

    (text,) = _blocks("yaml")
    assert parse_scenario(text).n_auv == 16
