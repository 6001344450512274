"""Sweep files: a base scenario, the fields to vary and the schemes to run (docs/sweeps.md).

A sweep is validated like a scenario: :func:`load_sweep` reads the YAML, resolves the base
scenario, checks every varied field path against it and expands the whole plan (every run's
scenario is validated before anything runs), so a typo or an out-of-range value fails at
once, naming the field (``grid.outer.Ncc: ... did you mean 'Nc'?``). Every problem is a
:class:`~auvdmpc.config.errors.ScenarioError`.

The plan is the product of the grid points (every combination of the ``grid`` values, in
file order, the last key varying fastest), the random draws (``random.count``), the schemes
and the ``collision`` settings. Random draw ``k`` is the same for every grid point and every
scheme (a paired design: schemes and gains are compared on the same initial conditions), and
depends only on ``random.seed``, ``k`` and the field path:

* field ``path`` of draw ``k`` comes from
  ``numpy.random.default_rng(SeedSequence(random.seed, spawn_key=(k, crc32(path))))``, so
  adding a field never changes the draws of another;
* with ``random.vary_seed`` (the default) draw ``k`` also gets its own scenario seed,
  ``SeedSequence(random.seed, spawn_key=(k,)).generate_state(1, uint64)[0] >> 11`` (53
  bits), which draws the initial states from the scenario's ``initial`` ranges (Section 4
  of the paper, with the redraw rule of docs/decisions.md "Simulation"), the random model
  errors and the noise.

A run's id is ``<scheme>-<16 hex digits>``: the SHA-256 of the resolved base scenario and
of the run's overrides. It depends on nothing else (not on the order of execution, the
number of workers or the machine), so an interrupted sweep restarted with the same file
finds its finished runs.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
import os
import re
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from auvdmpc.config.errors import (
    InvalidField,
    ScenarioError,
    describe_value,
    from_validation_error,
    join_path,
)
from auvdmpc.config.loader import (
    SCENARIO_SUFFIXES,
    _parse_yaml,
    _read_text,
    builtin_scenario,
    builtin_scenario_names,
    load_scenario,
    scenario_from_mapping,
    scenario_to_dict,
    with_overrides,
)
from auvdmpc.config.scenario import Count, NonNegativeInt, PositiveReal, Scenario, StrictBool

#: Largest number of runs in one sweep (planning validates every run's scenario first).
MAX_RUNS = 200_000

#: Random distributions of ``random.fields`` and what each takes.
DISTRIBUTIONS = {
    "uniform": "[low, high] with low < high (floats)",
    "log_uniform": "[low, high] with 0 < low < high (floats, uniform in log)",
    "integer": "[low, high] with low <= high (integers, both included)",
    "choice": "a non-empty list of values, drawn with equal probability",
}

#: Scenario path set by the ``collision`` key of a sweep.
COLLISION_PATH = "outer.collision.enabled"

_PATH_PATTERN = re.compile(r"[A-Za-z_]\w*(\[\d+\])*(\.[A-Za-z_]\w*(\[\d+\])*)*")
_PATH_PART = re.compile(r"([A-Za-z_]\w*)|\[(\d+)\]")
_NAME_PATTERN = re.compile(r"[^\x00-\x1f\x7f]+")
_PATH_EXAMPLES = "e.g. 'outer.Nc', 'outer.Q_f[0]', 'formation.n_auv'"

_HEADER = "# auvdmpc sweep; every key is documented in docs/sweeps.md\n"


def _canonical_json(value: object) -> str:
    """JSON text that is identical for equal values (sorted keys, shortest floats)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _check_path(path: object) -> str:
    """A dotted field path (``outer.Q_f[0]``), or ValueError."""
    if not isinstance(path, str) or not _PATH_PATTERN.fullmatch(path):
        raise ValueError(
            f"{describe_value(path)} is not a dotted field path; allowed: {_PATH_EXAMPLES}"
        )
    if path == "scheme" or path.startswith(("scheme.", "scheme[")):
        raise ValueError("the scheme is not varied here; list the schemes under 'schemes'")
    return path


def _path_parts(path: str) -> list[str | int]:
    return [name if name else int(index) for name, index in _PATH_PART.findall(path)]


def _overlaps(first: str, second: str) -> bool:
    """Whether two field paths address the same value (one contains the other)."""
    short, long = sorted((first, second), key=len)
    return long == short or long.startswith((short + ".", short + "["))


class _Spec(BaseModel):
    """Common configuration: unknown keys rejected, immutable, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Distribution(_Spec):
    """One random field of ``random.fields``: ``{uniform: [lo, hi]}``, ``{choice: [...]}``...

    Written in a sweep file as a mapping with exactly one key, the kind
    (:data:`DISTRIBUTIONS`).
    """

    kind: Literal["uniform", "log_uniform", "integer", "choice"]
    values: tuple[Any, ...] = Field(description="[low, high], or the values to choose from.")

    @model_validator(mode="before")
    @classmethod
    def _from_mapping(cls, data: Any) -> Any:
        """``{kind: arguments}`` to ``kind`` and ``values``, checking the arguments."""
        allowed = "; ".join(f"{{{kind}: {what}}}" for kind, what in DISTRIBUTIONS.items())
        if not isinstance(data, dict) or len(data) != 1:
            raise InvalidField(
                "", f"{describe_value(data)}; allowed: a mapping with one key: {allowed}"
            )
        ((kind, arguments),) = data.items()
        if kind not in DISTRIBUTIONS:
            raise InvalidField("", unknown_key=kind, valid_keys=tuple(DISTRIBUTIONS))
        if not isinstance(arguments, list) or not arguments:
            raise InvalidField(kind, f"{describe_value(arguments)}; allowed: {DISTRIBUTIONS[kind]}")
        if kind != "choice":
            _check_interval(kind, arguments)
        return {"kind": kind, "values": tuple(arguments)}

    def draw(self, rng: np.random.Generator) -> Any:
        """One value drawn with ``rng``."""
        if self.kind == "choice":
            return self.values[int(rng.integers(len(self.values)))]
        low, high = self.values
        if self.kind == "integer":
            return int(rng.integers(low, high, endpoint=True))
        if self.kind == "log_uniform":
            return float(math.exp(rng.uniform(math.log(low), math.log(high))))
        return float(rng.uniform(low, high))

    def to_yaml_value(self) -> dict[str, list[Any]]:
        """The sweep-file form, ``{kind: [...]}``."""
        return {self.kind: list(self.values)}


def _check_interval(kind: str, arguments: list[Any]) -> None:
    """``[low, high]`` of a uniform, log-uniform or integer distribution."""
    what = DISTRIBUTIONS[kind]
    integer = kind == "integer"

    def valid(x: object) -> bool:
        if isinstance(x, bool):
            return False
        if integer:
            return isinstance(x, int)
        return isinstance(x, int | float) and math.isfinite(x)

    if len(arguments) != 2 or not all(valid(x) for x in arguments):
        raise InvalidField(kind, f"{describe_value(arguments)}; allowed: {what}")
    low, high = arguments
    if (integer and low > high) or (not integer and low >= high):
        raise InvalidField(kind, f"low {low!r} is not below high {high!r}; allowed: {what}")
    if kind == "log_uniform" and low <= 0:
        raise InvalidField(kind, f"low {low!r} is not positive; allowed: {what}")


class RandomSpec(_Spec):
    """Seeded random draws: ``count`` draws of ``fields``, each with its own scenario seed."""

    count: Count = Field(description="Number of draws.")
    seed: NonNegativeInt = Field(default=0, description="Seed of every draw of the sweep.")
    vary_seed: StrictBool = Field(
        default=True,
        description="Give every draw its own scenario seed (initial states, model errors, "
        "noise); the 'initial conditions from the Section 4 ranges' case.",
    )
    fields: dict[str, Distribution] = Field(
        default_factory=dict, description="Field path to its distribution."
    )

    @field_validator("fields", mode="before")
    @classmethod
    def _field_paths(cls, fields: Any) -> Any:
        """Every key is a field path."""
        if isinstance(fields, dict):
            for path in fields:
                try:
                    _check_path(path)
                except ValueError as exc:
                    raise InvalidField(str(path), str(exc)) from None
        return fields


class SweepSpec(_Spec):
    """The keys of a sweep file, validated (docs/sweeps.md)."""

    name: str = Field(description="Name of the sweep (labels the summary).")
    base: Any = Field(
        default="paper",
        description="Base scenario: a builtin name, a scenario file (relative to the sweep "
        "file) or an inline scenario mapping.",
    )
    schemes: tuple[Literal["a", "b", "c"], ...] | None = Field(
        default=None, description="Schemes to run; default the base scenario's."
    )
    duration: PositiveReal | None = Field(
        default=None, description="Duration of every run [s]; default the base's."
    )
    collision: tuple[StrictBool, ...] | None = Field(
        default=None,
        description="Collision avoidance settings to run (outer.collision.enabled), e.g. "
        "[true, false]; default the base's.",
    )
    grid: dict[str, list[Any]] = Field(
        default_factory=dict, description="Field path to the list of its values."
    )
    random: RandomSpec | None = Field(default=None, description="Seeded random draws.")
    keep_results: StrictBool = Field(
        default=True, description="Write each run's result.nc (metrics are always written)."
    )

    @field_validator("name")
    @classmethod
    def _printable_name(cls, name: str) -> str:
        """One printable line."""
        if not _NAME_PATTERN.fullmatch(name) or name.strip() != name:
            raise ValueError(
                f"{describe_value(name)}; allowed: a non-empty single line of printable "
                "characters without leading or trailing spaces"
            )
        return name

    @field_validator("base")
    @classmethod
    def _base_kind(cls, base: Any) -> Any:
        """A non-empty string or a mapping."""
        if isinstance(base, dict) or (isinstance(base, str) and base.strip()):
            return base
        raise InvalidField(
            "",
            f"{type(base).__name__} {describe_value(base)}; allowed: a builtin scenario name, "
            "a scenario file path or an inline scenario mapping",
        )

    @field_validator("schemes", "collision")
    @classmethod
    def _distinct(cls, values: tuple[Any, ...] | None) -> tuple[Any, ...] | None:
        """At least one value, none repeated."""
        if values is None:
            return None
        if not values:
            raise InvalidField("", "an empty list; allowed: at least one value")
        for k, value in enumerate(values):
            if value in values[:k]:
                raise InvalidField(
                    "", f"item {k} ({value!r}) repeats an earlier one; allowed: each once"
                )
        return values

    @field_validator("grid", mode="before")
    @classmethod
    def _grid_paths(cls, grid: Any) -> Any:
        """Every key is a field path."""
        if isinstance(grid, dict):
            for path in grid:
                try:
                    _check_path(path)
                except ValueError as exc:
                    raise InvalidField(str(path), str(exc)) from None
        return grid

    @field_validator("grid")
    @classmethod
    def _grid_values(cls, grid: dict[str, list[Any]]) -> dict[str, list[Any]]:
        """Every list is non-empty and repeats no value."""
        for path, values in grid.items():
            if not values:
                raise InvalidField(path, "an empty list; allowed: at least one value")
            seen: list[str] = []
            for k, value in enumerate(values):
                try:
                    text = _canonical_json(value)
                except ValueError:
                    raise InvalidField(
                        f"{path}[{k}]", f"{describe_value(value)}; allowed: finite numbers"
                    ) from None
                if text in seen:
                    raise InvalidField(
                        f"{path}[{k}]",
                        f"{describe_value(value)} is listed twice; allowed: each value once",
                    )
                seen.append(text)
        return grid

    @model_validator(mode="after")
    def _no_overlaps(self) -> SweepSpec:
        """No value is set twice (by two varied paths, or a path and a top-level key)."""
        fields = self.random.fields if self.random is not None else {}
        varied = [(f"grid.{path}", path) for path in self.grid]
        varied += [(f"random.fields.{path}", path) for path in fields]
        for k, (where, path) in enumerate(varied):
            for other_where, other in varied[:k]:
                if _overlaps(path, other):
                    raise InvalidField(
                        where, f"sets the same value as {other_where}; vary each field once"
                    )
        fixed = [("duration", "duration", self.duration is not None)]
        fixed.append(("collision", COLLISION_PATH, self.collision is not None))
        fixed.append(
            ("random.vary_seed", "seed", self.random is not None and self.random.vary_seed)
        )
        for key, path, given in fixed:
            for where, other in varied:
                if given and _overlaps(path, other):
                    hint = "; set random.vary_seed: false to vary it" if path == "seed" else ""
                    raise InvalidField(key, f"sets {path}, which {where} varies too{hint}")
        n_runs = self.n_grid_points * (self.random.count if self.random is not None else 1)
        n_runs *= len(self.schemes or "x") * len(self.collision or "x")
        if n_runs > MAX_RUNS:
            raise InvalidField(
                "grid" if self.grid else "random.count",
                f"the sweep has {n_runs} runs; allowed: at most {MAX_RUNS} (split it)",
            )
        return self

    @property
    def n_grid_points(self) -> int:
        """Number of combinations of the grid values (1 without a grid)."""
        return math.prod(len(values) for values in self.grid.values())


@dataclass(frozen=True)
class PlannedRun:
    """One run of a sweep: which scheme, seed and varied values, and its id."""

    run_id: str
    """``<scheme>-<16 hex digits>``, from the resolved base and :meth:`overrides` only."""
    index: int
    """Position in the plan (grid point, then draw, then scheme, then collision)."""
    grid_point: int
    """Index of the grid combination (0 without a grid)."""
    draw: int | None
    """Index of the random draw (``None`` without ``random``)."""
    scheme: str
    collision: bool | None
    """Collision avoidance, or ``None`` for the base's setting."""
    seed: int
    """Scenario seed of the run."""
    values: tuple[tuple[str, Any], ...]
    """Varied values, (field path, value): the grid's, then the random fields'."""

    def overrides(self) -> dict[str, Any]:
        """Dotted paths to values, for :func:`auvdmpc.config.with_overrides` on the base."""
        return run_overrides(self.values, self.seed, self.scheme, self.collision)


def run_overrides(
    values: tuple[tuple[str, Any], ...], seed: int, scheme: str, collision: bool | None
) -> dict[str, Any]:
    """Overrides of one run: its varied values, then its seed, scheme and collision setting."""
    updates: dict[str, Any] = dict(values)
    updates["seed"] = seed
    updates["scheme"] = scheme
    if collision is not None:
        updates[COLLISION_PATH] = collision
    return updates


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the file's keys, the resolved base scenario and every run."""

    spec: SweepSpec
    base: Scenario
    """The base scenario with the sweep's ``duration`` applied."""
    runs: tuple[PlannedRun, ...]
    source: str | None = None

    @property
    def name(self) -> str:
        """The sweep's name."""
        return self.spec.name

    @property
    def schemes(self) -> tuple[str, ...]:
        """Schemes run, in file order."""
        return self.spec.schemes or (self.base.scheme,)

    @property
    def varied_paths(self) -> tuple[str, ...]:
        """Field paths varied by the grid, then by the random draws."""
        fields = self.spec.random.fields if self.spec.random is not None else {}
        return (*self.spec.grid, *fields)

    def scenario_for(self, run: PlannedRun) -> Scenario:
        """The validated scenario of one run."""
        return with_overrides(self.base, run.overrides())


def draw_seed(random_seed: int, draw: int) -> int:
    """Scenario seed of random draw ``draw`` (module docstring)."""
    sequence = np.random.SeedSequence(random_seed, spawn_key=(draw,))
    # 53 bits: exact in JSON readers that use doubles, and in a signed 64-bit table column
    return int(sequence.generate_state(1, dtype=np.uint64)[0]) >> 11


def field_generator(random_seed: int, draw: int, path: str) -> np.random.Generator:
    """Generator of field ``path`` in random draw ``draw`` (module docstring)."""
    key = (draw, zlib.crc32(path.encode("utf-8")))
    return np.random.default_rng(np.random.SeedSequence(random_seed, spawn_key=key))


def _prefixed(exc: ScenarioError, key: str, note: str = "") -> ScenarioError:
    """A scenario error found inside sweep key ``key`` (``base``), with the key in front."""
    inner = exc.field
    if inner and exc.problem.startswith(inner):
        message = f"{key}.{exc.problem}"
    else:
        message = f"{key}: {exc.problem}"
    field = f"{key}.{inner}" if inner else key
    return ScenarioError(message + note, field=field)


def _resolve_base(base: Any, base_dir: Path | None) -> Scenario:
    """The base scenario of a sweep: inline mapping, scenario file or builtin name."""
    if isinstance(base, dict):
        try:
            return scenario_from_mapping(base)
        except ScenarioError as exc:
            raise _prefixed(exc, "base") from None
    candidate = Path(base)
    if not candidate.is_absolute() and base_dir is not None:
        candidate = base_dir / candidate
    if candidate.is_file():
        try:
            return load_scenario(candidate)
        except ScenarioError as exc:
            raise _prefixed(exc, "base", f" (scenario file {base})") from None
    names = builtin_scenario_names()
    if base in names:
        return builtin_scenario(base)
    close = difflib.get_close_matches(base, names, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ScenarioError(
        f"base: {describe_value(base)} is neither a scenario file (paths are relative to the "
        f"sweep file) nor a builtin scenario{hint} (builtin scenarios: {', '.join(names)})",
        field="base",
    )


def _check_against_base(where: str, path: str, base: dict[str, Any]) -> None:
    """Fail fast when ``path`` names no field of the base scenario (with a suggestion)."""
    parts = _path_parts(path)
    node: Any = base
    for depth, part in enumerate(parts):
        here = join_path(*parts[:depth]) or "the scenario"
        if isinstance(part, int):
            if node is None:
                raise ScenarioError(
                    f"{where}: {here} is null in the base scenario, so it has no item {part}; "
                    f"vary {here} as a whole or give it in the base",
                    field=where,
                )
            if not isinstance(node, list) or part >= len(node):
                size = len(node) if isinstance(node, list) else 0
                raise ScenarioError(
                    f"{where}: index {part} is out of range ({here} has {size} items in the "
                    "base scenario)",
                    field=where,
                )
        elif node is None:
            return  # a null section is created by the override; the plan validates it
        elif not isinstance(node, dict):
            raise ScenarioError(
                f"{where}: {here} is a value, not a section, in the base scenario", field=where
            )
        elif part not in node:
            close = difflib.get_close_matches(part, list(node), n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else f"; keys: {', '.join(node)}"
            raise ScenarioError(f"{where}: unknown key {part!r} in {here}{hint}", field=where)
        node = node[part]


def _run_id(base_digest: str, scheme: str, overrides: Mapping[str, Any]) -> str:
    text = base_digest + "\n" + _canonical_json(dict(overrides))
    return f"{scheme}-{hashlib.sha256(text.encode('utf-8')).hexdigest()[:16]}"


def _blame(
    spec: SweepSpec,
    values: tuple[tuple[str, Any], ...],
    draw: int | None,
    scheme: str,
    exc: ScenarioError,
) -> ScenarioError:
    """The sweep key whose value made a run invalid, named in front of the scenario error."""
    grid_keys = set(spec.grid)
    inner = exc.field or ""
    for path, value in values:
        if inner and _overlaps(path, inner):
            where = f"grid.{path}" if path in grid_keys else f"random.fields.{path}"
            drawn = f" (draw {draw})" if path not in grid_keys else ""
            return ScenarioError(
                f"{where}: value {describe_value(value)}{drawn} gives an invalid scenario: "
                f"{exc.problem}",
                field=where,
            )
    where = "grid" if spec.grid else "random.fields"
    combination = ", ".join(f"{path} = {describe_value(value)}" for path, value in values)
    return ScenarioError(
        f"{where}: the run with {combination or 'the base values'} (scheme {scheme}) "
        f"gives an invalid scenario: {exc.problem}",
        field=inner or where,
    )


def _plan(spec: SweepSpec, base: Scenario) -> tuple[PlannedRun, ...]:
    """Every run of the sweep, each scenario validated; duplicate runs rejected."""
    base_digest = hashlib.sha256(_canonical_json(scenario_to_dict(base)).encode()).hexdigest()
    schemes = spec.schemes or (base.scheme,)
    collisions: tuple[bool | None, ...] = spec.collision or (None,)
    random = spec.random
    draws: list[tuple[int | None, int | None, tuple[tuple[str, Any], ...]]] = []
    if random is None:
        draws.append((None, None, ()))
    else:
        for k in range(random.count):
            drawn = tuple(
                (path, dist.draw(field_generator(random.seed, k, path)))
                for path, dist in random.fields.items()
            )
            draws.append((k, draw_seed(random.seed, k) if random.vary_seed else None, drawn))
    grid_points = list(itertools.product(*spec.grid.values()))
    runs: list[PlannedRun] = []
    first_index: dict[str, int] = {}
    for point, combination in enumerate(grid_points):
        grid_values = tuple(zip(spec.grid, combination, strict=True))
        grid_seed = dict(grid_values).get("seed", base.seed)
        for draw, seed, drawn in draws:
            for scheme in schemes:
                for collision in collisions:
                    values = grid_values + drawn
                    run_seed = grid_seed if seed is None else seed
                    overrides = run_overrides(values, run_seed, scheme, collision)
                    try:
                        with_overrides(base, overrides)
                    except ScenarioError as exc:
                        raise _blame(spec, values, draw, scheme, exc) from None
                    run_id = _run_id(base_digest, scheme, overrides)
                    if run_id in first_index:
                        raise ScenarioError(
                            f"random: runs {first_index[run_id]} and {len(runs)} are identical "
                            f"(same values and seed); vary the seed (random.vary_seed: true) or "
                            "use fewer draws",
                            field="random",
                        )
                    first_index[run_id] = len(runs)
                    runs.append(
                        PlannedRun(
                            run_id=run_id,
                            index=len(runs),
                            grid_point=point,
                            draw=draw,
                            scheme=scheme,
                            collision=collision,
                            seed=run_seed,
                            values=values,
                        )
                    )
    return tuple(runs)


def sweep_from_mapping(
    data: object, source: str | None = None, base_dir: str | os.PathLike[str] | None = None
) -> Sweep:
    """Validate a parsed sweep document, resolve its base and plan every run.

    Parameters
    ----------
    data
        The parsed document: a mapping of sweep keys (docs/sweeps.md).
    source
        Where it came from (a file path), for messages.
    base_dir
        Folder that a relative ``base`` file path is relative to (the sweep file's folder);
        ``None``: the current directory.

    Raises
    ------
    ScenarioError
        Any invalid key or value, an unknown varied field (with the closest key suggested),
        or a run whose scenario is invalid; the message names the sweep key.
    """
    if data is None or data == {}:
        raise ScenarioError(
            "the sweep is empty; the smallest valid sweep is 'name: <name>' (the paper scenario "
            "with its scheme)",
            source=source,
        )
    if not isinstance(data, Mapping):
        raise ScenarioError(
            f"a sweep is a mapping of keys to values, got a {type(data).__name__} "
            f"{describe_value(data)}",
            source=source,
        )
    try:
        spec = SweepSpec.model_validate(dict(data))
    except ValidationError as exc:
        raise from_validation_error(exc, SweepSpec, source) from None
    try:
        base = _resolve_base(spec.base, Path(base_dir) if base_dir is not None else None)
        if spec.duration is not None:
            try:
                base = with_overrides(base, {"duration": spec.duration})
            except ScenarioError as exc:
                raise ScenarioError(
                    f"duration: {spec.duration:g} s gives an invalid base scenario: {exc.problem}",
                    field="duration",
                ) from None
        base_dict = scenario_to_dict(base)
        for path in spec.grid:
            _check_against_base(f"grid.{path}", path, base_dict)
        for path in spec.random.fields if spec.random is not None else ():
            _check_against_base(f"random.fields.{path}", path, base_dict)
        runs = _plan(spec, base)
    except ScenarioError as exc:
        raise ScenarioError(exc.problem, field=exc.field, source=source) from None
    return Sweep(spec=spec, base=base, runs=runs, source=source)


def parse_sweep(
    text: str, source: str | None = None, base_dir: str | os.PathLike[str] | None = None
) -> Sweep:
    """Validate YAML text into a :class:`Sweep` (see :func:`sweep_from_mapping`)."""
    return sweep_from_mapping(_parse_yaml(text, source), source, base_dir)


def load_sweep(source: str | os.PathLike[str]) -> Sweep:
    """Load a sweep from a YAML file or from YAML text.

    Parameters
    ----------
    source
        A path (``pathlib.Path``, or a string naming an existing file or ending in
        ``.yaml``/``.yml``), or otherwise YAML text. A relative ``base`` file is looked up
        next to the sweep file (or in the current directory for text).

    Returns
    -------
    Sweep
        The validated sweep with every run planned.

    Raises
    ------
    ScenarioError
        Anything invalid in the file, its base scenario or any planned run.
    OSError
        The file cannot be read.
    """
    if isinstance(source, str) and (
        "\n" in source or not (source.endswith(SCENARIO_SUFFIXES) or os.path.isfile(source))
    ):
        return parse_sweep(source)
    path = Path(source)
    return parse_sweep(_read_text(path), str(path), path.parent)


def sweep_to_yaml(sweep: Sweep) -> str:
    """YAML text of a sweep with its base scenario inline; :func:`load_sweep` reads it back
    to the same runs (the same ids)."""
    document = sweep.spec.model_dump(mode="json", exclude={"base", "random"})
    document["base"] = scenario_to_dict(sweep.base)
    if sweep.spec.random is not None:
        random = sweep.spec.random
        document["random"] = {
            "count": random.count,
            "seed": random.seed,
            "vary_seed": random.vary_seed,
            "fields": {path: dist.to_yaml_value() for path, dist in random.fields.items()},
        }
    ordered = {key: document[key] for key in SweepSpec.model_fields if key in document}
    body = yaml.safe_dump(
        ordered, sort_keys=False, default_flow_style=None, allow_unicode=True, width=100
    )
    return _HEADER + body
