"""Reading, writing and deriving scenarios.

``load_scenario`` reads a YAML file (or YAML text), ``builtin_scenario`` one of the shipped
scenarios (``paper``, ``paper-literal``), ``scenario_to_yaml`` writes one back
(``load_scenario(scenario_to_yaml(s)) == s``) and ``with_overrides`` derives a scenario
from dotted paths, for sweeps. Every problem is a :class:`~auvdmpc.config.errors.ScenarioError`
whose message names the field, the bad value and what is allowed; only an unreadable file
raises :class:`OSError`.
"""

from __future__ import annotations

import difflib
import os
import re
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import ValidationError

from auvdmpc.config.errors import ScenarioError, describe_value, from_validation_error, join_path
from auvdmpc.config.scenario import Scenario, TopologyConfig, ring_adjacency

#: File name endings treated as scenario files when ``load_scenario`` gets a string.
SCENARIO_SUFFIXES = (".yaml", ".yml")

#: Largest scenario file read (bytes): an N = 5000 adjacency is about 75 MB of text.
MAX_FILE_BYTES = 128 * 2**20

#: Largest number of values in a document after expanding YAML aliases (so a small file
#: of nested aliases cannot expand into billions of values).
MAX_DOCUMENT_VALUES = 64 * 10**6

_TOO_DEEP = "the document is nested too deeply; a scenario nests a few levels"

_HEADER = "# auvdmpc scenario; every field is documented in docs/scenario.md\n"

_PATH_PATTERN = re.compile(r"[A-Za-z_]\w*(\[\d+\])*(\.[A-Za-z_]\w*(\[\d+\])*)*")
_PATH_PART = re.compile(r"([A-Za-z_]\w*)|\[(\d+)\]")

# YAML 1.1 (PyYAML) reads 1e7 as text; scenario files follow YAML 1.2, where it is a float.
_FLOAT_12 = re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)[eE][-+]?[0-9]+$")


class _ScenarioLoader(yaml.SafeLoader):
    """Safe YAML loader that rejects duplicate keys and reads 1e7 as a number."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[object] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
            except TypeError:
                raise yaml.constructor.ConstructorError(
                    None, None, f"unhashable key {describe_value(key)}", key_node.start_mark
                ) from None
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_ScenarioLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))


def _document_values(value: object, memo: dict[int, int]) -> int:
    """Number of values in ``value`` with shared (aliased) containers counted per use."""
    if not isinstance(value, dict | list):
        return 1
    key = id(value)
    if key not in memo:
        memo[key] = 0  # a self-referencing alias counts once, not forever
        children = value.values() if isinstance(value, dict) else value
        memo[key] = 1 + sum(_document_values(child, memo) for child in children)
    return memo[key]


def _parse_yaml(text: str, source: str | None) -> object:
    """YAML text to Python objects; every failure as a ScenarioError with its line."""
    if "\x00" in text:
        raise ScenarioError(
            "binary file (contains NUL bytes); a scenario is YAML text", source=source
        )
    try:
        data = yaml.load(text, Loader=_ScenarioLoader)  # a SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = exc.problem or exc.context or "cannot be parsed"
        raise ScenarioError(f"invalid YAML{where}: {problem}", source=source) from None
    except yaml.reader.ReaderError as exc:
        line = text[: exc.position].count("\n") + 1
        raise ScenarioError(
            f"invalid YAML at line {line}: unacceptable character #x{exc.character:04x} "
            "(control characters are not allowed)",
            source=source,
        ) from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"invalid YAML: {exc}", source=source) from None
    except RecursionError:
        raise ScenarioError(_TOO_DEEP, source=source) from None
    try:
        size = _document_values(data, {})
    except RecursionError:
        raise ScenarioError(_TOO_DEEP, source=source) from None
    if size > MAX_DOCUMENT_VALUES:
        raise ScenarioError(
            f"the document expands to more than {MAX_DOCUMENT_VALUES} values (YAML aliases?); "
            "allowed: a plain scenario",
            source=source,
        )
    return data


def scenario_from_mapping(data: object, source: str | None = None) -> Scenario:
    """Validate a mapping (parsed YAML) into a :class:`Scenario`.

    Parameters
    ----------
    data
        The parsed document: a mapping of section names to values.
    source
        Where it came from, for messages.

    Raises
    ------
    ScenarioError
        When ``data`` is empty, not a mapping, or any field is invalid.
    """
    if data is None or data == {}:
        raise ScenarioError(
            "the scenario is empty; the smallest valid scenario is 'name: <name>' (every "
            "other field then takes the paper scenario's value)",
            source=source,
        )
    if not isinstance(data, Mapping):
        hint = " (to load a file, pass a pathlib.Path)" if isinstance(data, str) else ""
        raise ScenarioError(
            f"a scenario is a mapping of section names to values, got a "
            f"{type(data).__name__} {describe_value(data)}{hint}",
            source=source,
        )
    try:
        return Scenario.model_validate(dict(data))
    except ValidationError as exc:
        raise from_validation_error(exc, Scenario, source) from None


def parse_scenario(text: str, source: str | None = None) -> Scenario:
    """Validate YAML text into a :class:`Scenario` (see :func:`scenario_from_mapping`)."""
    return scenario_from_mapping(_parse_yaml(text, source), source)


def _read_text(path: Path) -> str:
    """File contents as text; size and encoding problems as ScenarioError."""
    source = str(path)
    with path.open("rb") as stream:
        raw = stream.read(MAX_FILE_BYTES + 1)
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(
            f"file is larger than {MAX_FILE_BYTES // 2**20} MiB; a scenario is a small YAML text",
            source=source,
        )
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"not a UTF-8 text file (byte 0x{raw[exc.start]:02x} at offset {exc.start}); a "
            "scenario is YAML text",
            source=source,
        ) from None


def load_scenario(source: str | os.PathLike[str]) -> Scenario:
    """Load a scenario from a YAML file or from YAML text.

    Parameters
    ----------
    source
        A path (``pathlib.Path``, or a string naming an existing file or ending in
        ``.yaml``/``.yml``), or otherwise YAML text such as ``"name: x"``.

    Returns
    -------
    Scenario
        The validated scenario; omitted fields take the paper scenario's values.

    Raises
    ------
    ScenarioError
        Empty, binary or non-UTF-8 file, invalid YAML, or an invalid field.
    OSError
        The file cannot be read.
    """
    if isinstance(source, os.PathLike):
        path = Path(source)
        return parse_scenario(_read_text(path), str(path))
    if not isinstance(source, str):
        raise TypeError(f"source: expected a path or YAML text, got {type(source).__name__}")
    if "\n" not in source and (source.endswith(SCENARIO_SUFFIXES) or os.path.isfile(source)):
        return parse_scenario(_read_text(Path(source)), source)
    return parse_scenario(source)


def builtin_scenario_names() -> tuple[str, ...]:
    """Names of the shipped scenarios (``src/auvdmpc/config/scenarios/*.yaml``), sorted."""
    folder = resources.files("auvdmpc.config").joinpath("scenarios")
    return tuple(
        sorted(
            entry.name.removesuffix(".yaml")
            for entry in folder.iterdir()
            if entry.name.endswith(".yaml")
        )
    )


def builtin_scenario_text(name: str) -> str:
    """The shipped YAML of a builtin scenario, comments included (for users to copy)."""
    names = builtin_scenario_names()
    if name not in names:
        close = difflib.get_close_matches(str(name), names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ScenarioError(
            f"unknown builtin scenario {describe_value(name)}{hint} (builtin scenarios: "
            f"{', '.join(names)})"
        )
    folder = resources.files("auvdmpc.config").joinpath("scenarios")
    return folder.joinpath(f"{name}.yaml").read_text(encoding="utf-8")


def builtin_scenario(name: str) -> Scenario:
    """A shipped scenario by name: ``paper`` (the default) or ``paper-literal``."""
    return parse_scenario(builtin_scenario_text(name), f"builtin scenario {name!r}")


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The scenario as plain YAML/JSON types (lists, dicts, numbers, strings, booleans)."""
    return scenario.model_dump(mode="json", by_alias=True)


#: libyaml's emitter where PyYAML has it: the same text (tests/test_config.py checks every
#: example) in a quarter of the time; every run writes its scenario into result.nc
#: (10 ms of a 0.7 s paper run with the Python emitter, BENCHMARKS.md "Side by side").
_DUMPER: type = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def scenario_to_yaml(scenario: Scenario) -> str:
    """YAML text of a scenario, with every field explicit; ``load_scenario`` reads it back.

    Floats are written with Python's shortest round-trip representation, so
    ``load_scenario(scenario_to_yaml(s)) == s`` exactly.
    """
    body = yaml.dump(
        scenario_to_dict(scenario),
        Dumper=_DUMPER,
        sort_keys=False,
        default_flow_style=None,
        allow_unicode=True,
        width=100,
    )
    return _HEADER + body


def _plain(value: object) -> object:
    """Override values as YAML types (numpy scalars and arrays, tuples become lists)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(item) for item in value]
    return value


def _set_path(data: dict[str, Any], path: str, value: object) -> None:
    """Set ``data`` at a dotted path with optional indices: ``outer.Q_f[0]``."""
    if not isinstance(path, str) or not _PATH_PATTERN.fullmatch(path):
        raise ScenarioError(
            f"override path {describe_value(path)} is not a dotted field path; allowed: e.g. "
            "'outer.Nc', 'outer.Q_f[0]', 'faults.comm.link_down[0].at'",
            source="overrides",
        )
    parts: list[str | int] = [
        name if name else int(index) for name, index in _PATH_PART.findall(path)
    ]
    node: Any = data
    for depth, part in enumerate(parts):
        here = join_path(*parts[:depth])
        last = depth == len(parts) - 1
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                size = len(node) if isinstance(node, list) else 0
                raise ScenarioError(
                    f"override {path!r}: index {part} is out of range ({here} has {size} items)",
                    field=here,
                    source="overrides",
                )
        elif not isinstance(node, dict):
            raise ScenarioError(
                f"override {path!r}: {here} is not a section", field=here, source="overrides"
            )
        if last:
            node[part] = value
            return
        if isinstance(part, str) and node.get(part) is None:
            # A null section (e.g. laguerre: null) is created; a null list has no items.
            node[part] = [] if isinstance(parts[depth + 1], int) else {}
        node = node[part]


def with_overrides(scenario: Scenario, overrides: Mapping[str, object]) -> Scenario:
    """A new scenario with some fields replaced, for sweeps.

    Parameters
    ----------
    scenario
        The base scenario (not modified).
    overrides
        Dotted field paths to new values, e.g. ``{"outer.Nc": 5, "outer.Q_f[0]": 50.0,
        "formation.kind": "line", "formation.n_auv": 6}``. Numpy values are accepted.

    Returns
    -------
    Scenario
        The validated new scenario. When ``formation.n_auv`` changes and the base uses the
        default ring graph (and no ``topology`` override is given), the new scenario gets
        the default graph of the new N.

    Raises
    ------
    ScenarioError
        A malformed path, or a resulting scenario that is invalid (the message names the
        field, as for a file).
    """
    data = scenario_to_dict(scenario)
    for path, value in overrides.items():
        _set_path(data, path, _plain(value))
    formation = data.get("formation")
    new_n = formation.get("n_auv") if isinstance(formation, dict) else None
    default_graph = scenario.topology == TopologyConfig(
        adjacency=ring_adjacency(scenario.n_auv),
        hears_leader=(True,) * scenario.n_auv,
        exchanges_per_step=scenario.topology.exchanges_per_step,
    )
    touches_graph = any(
        path == "topology" or path.startswith(("topology.", "topology[")) for path in overrides
    )
    if new_n != scenario.n_auv and default_graph and not touches_graph:
        data["topology"] = {"exchanges_per_step": scenario.topology.exchanges_per_step}
    return scenario_from_mapping(data, source="overrides")
