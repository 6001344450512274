"""The scenario loader under fuzzing: no input makes it, or the CLI, fail other than cleanly.

Hypothesis mutates valid scenarios (every leaf replaced by values of the wrong type, NaN,
infinities, extreme numbers, deep structures; keys dropped or added) and feeds raw text
and bytes; every input must give a Scenario or a ScenarioError, and ``auvdmpc validate``
must exit 0 or 2 with one line on stderr. Atheris (coverage-guided, when installed) does
the same on raw bytes in a subprocess.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from auvdmpc import cli
from auvdmpc.config import Scenario, ScenarioError, parse_scenario, scenario_to_yaml
from auvdmpc.experiments.runner import apply_run_options

REPO = Path(__file__).resolve().parents[1]
INVALID = Path(__file__).resolve().parent / "data" / "invalid"

SMALL = textwrap.dedent(
    """
    name: fuzz
    duration: 10.0
    formation: {kind: line, n_auv: 3, spacing: 8.0}
    initial:
      kind: explicit
      eta: [[28.0, -4.0, -2.0, 0.05, 1.2], [31.0, 5.0, -4.0, -0.05, 2.0], [20.0, 10.0, -3.0, 0, 1]]
    faults:
      comm: {loss_probability: 0.1, link_down: [{from: 1, to: 2, at: 5.0}]}
      actuation: {degrade: [{auv: 1, dof: 0, fraction: 0.5, at: 2.0}]}
    """
)
PARSED = parse_scenario(SMALL)
BASE: dict[str, Any] = yaml.safe_load(scenario_to_yaml(PARSED))

FUZZ = settings(
    max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None
)

#: Numbers that break naive code: NaN, infinities, signed zero, huge and tiny magnitudes.
nasty_numbers = st.sampled_from(
    [math.nan, math.inf, -math.inf, -0.0, 0.0, 1e308, -1e308, 5e-324, 2**63, -(2**63), 10**9]
)
# Integers stay small: a valid N in the thousands is legitimate (and slow to validate).
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 40),
    st.floats(allow_nan=True, allow_infinity=True),
    nasty_numbers,
    st.text(max_size=12),
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)


def _paths(tree: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path (keys and indices) into a dumped scenario, containers included."""
    found = [prefix] if prefix else []
    if isinstance(tree, dict):
        for key, item in tree.items():
            found += _paths(item, (*prefix, key))
    elif isinstance(tree, list):
        for index, item in enumerate(tree):
            found += _paths(item, (*prefix, index))
    return found


PATHS = _paths(BASE)


def _copy(tree: Any) -> Any:
    if isinstance(tree, dict):
        return {k: _copy(v) for k, v in tree.items()}
    if isinstance(tree, list):
        return [_copy(v) for v in tree]
    return tree


@st.composite
def mutated_scenarios(draw: st.DrawFn) -> Any:
    """The small scenario with one to three leaves or sections replaced, dropped or added."""
    tree = _copy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        parent: Any = tree
        try:
            for key in path[:-1]:
                parent = parent[key]
            action = draw(st.sampled_from(["replace", "replace", "drop", "add"]))
            if action == "replace":
                parent[path[-1]] = draw(values)
            elif action == "drop" and isinstance(parent, dict):
                del parent[path[-1]]
            elif isinstance(parent, dict):
                parent[draw(st.text(min_size=1, max_size=10))] = draw(values)
            elif isinstance(parent, list):
                parent.append(draw(values))
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed or replaced this path
    return tree


def _validate_cli(path: Path) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli.main(["validate", str(path)])
    return status, out.getvalue(), err.getvalue()


def _check_cli_outcome(status: int, out: str, err: str) -> None:
    assert status in (0, 2), err
    assert "Traceback" not in out + err
    if status == 2:
        assert out == "" and err.startswith("error: ") and err.count("\n") == 1
    else:
        assert out.startswith("OK: ") and err == ""


def _parse_or_error(text: str) -> None:
    try:
        scenario = parse_scenario(text)
    except ScenarioError as exc:
        assert str(exc)  # (the CLI prints it on one line, checked below)
    else:
        assert isinstance(scenario, Scenario)


@FUZZ
@given(mutated_scenarios())
def test_mutated_scenarios_validate_or_fail_cleanly(tree: Any) -> None:
    text = yaml.safe_dump(tree, allow_unicode=True)
    _parse_or_error(text)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.yaml"
        path.write_text(text, encoding="utf-8")
        _check_cli_outcome(*_validate_cli(path))


@FUZZ
@given(st.text(max_size=400))
def test_arbitrary_text_validates_or_fails_cleanly(text: str) -> None:
    _parse_or_error(text)


@FUZZ
@given(st.binary(max_size=400))
def test_arbitrary_bytes_exit_0_or_2(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.yaml"
        path.write_bytes(data)
        _check_cli_outcome(*_validate_cli(path))


@FUZZ
@given(
    st.one_of(st.none(), st.text(max_size=3)),
    st.one_of(st.none(), st.integers(-(2**70), 2**70)),
    st.one_of(st.none(), nasty_numbers, st.floats(-1e3, 1e3)),
)
def test_run_options_give_a_scenario_or_a_scenario_error(
    scheme: str | None, seed: int | None, duration: float | None
) -> None:
    """``auvdmpc run``'s --scheme, --seed and --duration on a valid scenario: a scenario,
    or a ScenarioError naming the field (a raw pydantic error was reported as an internal
    error)."""
    try:
        scenario = apply_run_options(PARSED, scheme=scheme, seed=seed, duration=duration)
    except ScenarioError as exc:
        assert exc.field, exc
    else:
        assert isinstance(scenario, Scenario)


@settings(max_examples=60, deadline=None, database=None)
@given(st.sampled_from(sorted(p.name for p in INVALID.iterdir())), st.data())
def test_corrupted_invalid_files_fail_cleanly(name: str, data: st.DataObject) -> None:
    """Byte-level corruption (flips, cuts, insertions) of the invalid files of the suite."""
    raw = bytearray((INVALID / name).read_bytes())
    for _ in range(data.draw(st.integers(1, 4))):
        if not raw:
            break
        at = data.draw(st.integers(0, len(raw) - 1))
        kind = data.draw(st.sampled_from(["flip", "cut", "insert"]))
        if kind == "flip":
            raw[at] ^= 1 << data.draw(st.integers(0, 7))
        elif kind == "cut":
            del raw[at:]
        else:
            raw[at:at] = data.draw(st.binary(min_size=1, max_size=8))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        path.write_bytes(bytes(raw))
        _check_cli_outcome(*_validate_cli(path))


_ATHERIS_TARGET = """
import contextlib, io, os, sys, tempfile
import atheris

# instrument the loader and the CLI only (the model modules they import are compiled code)
with atheris.instrument_imports(include=["auvdmpc.config", "auvdmpc.cli"]):
    from auvdmpc import cli
    from auvdmpc.config import ScenarioError, parse_scenario

DIR = tempfile.mkdtemp()
PATH = os.path.join(DIR, "s.yaml")


def one_input(data: bytes) -> None:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = None
    if text is not None:
        try:
            parse_scenario(text)
        except ScenarioError:
            pass
    with open(PATH, "wb") as fh:
        fh.write(data)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli.main(["validate", PATH])
    if status not in (0, 2) or "Traceback" in err.getvalue() or err.getvalue().count("\\n") > 1:
        raise RuntimeError(f"validate exited {status}: {err.getvalue()!r}")


atheris.Setup(sys.argv, one_input)
atheris.Fuzz()
"""


def test_atheris_finds_no_crash(tmp_path: Path) -> None:
    pytest.importorskip("atheris")
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    shutil.copy(REPO / "src" / "auvdmpc" / "config" / "scenarios" / "paper.yaml", corpus)
    for name in ("unknown_key_top.yaml", "nan_weight.yaml", "fault_missing_link.yaml"):
        shutil.copy(INVALID / name, corpus)
    done = subprocess.run(
        [sys.executable, "-c", _ATHERIS_TARGET, "-runs=400", "-max_len=2048", "-seed=1",
         str(corpus)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        env={**os.environ, "PYTHONHASHSEED": "0"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Done 400 runs" in done.stderr
