"""Errors of the scenario layer: one exception type with one clear message.

Every problem with a scenario, whatever its origin (unreadable bytes, invalid YAML, a value
out of range, two fields that contradict each other), reaches the user as a
:class:`ScenarioError` whose message names the field path (``outer.Nc``), the bad value and
what is allowed. Pydantic's :class:`~pydantic.ValidationError` is translated here, so the
rest of the package never shows a raw validation report.
"""

from __future__ import annotations

import difflib
import types
import typing
from collections.abc import Sequence

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

#: Longest representation of an offending value quoted in a message.
_MAX_VALUE_CHARS = 80


class ScenarioError(ValueError):
    """An invalid scenario (file, text or mapping).

    Parameters
    ----------
    problem
        What is wrong, starting with the field path when there is one.
    field
        Dotted path of the offending field (``outer.collision.r_s``, ``initial.eta[2]``),
        or ``None`` when the problem is the document itself (empty, not YAML, binary).
    source
        Where the scenario came from (a file path or a builtin name), or ``None``.
    """

    def __init__(self, problem: str, *, field: str | None = None, source: str | None = None):
        self.problem = problem
        self.field = field
        self.source = source
        super().__init__(f"{source}: {problem}" if source else problem)


class InvalidField(ValueError):
    """Raised inside a model validator to report a problem at a field below the model.

    The translation of the validation error joins the location of the model that raised
    it with ``field``, so a check written in :class:`OuterConfig` as
    ``InvalidField("Nc", ...)`` is reported as ``outer.Nc``.

    Parameters
    ----------
    field
        Dotted path relative to the model whose validator raises.
    problem
        What is wrong: the bad value and what is allowed (the path is added in front).
    unknown_key, valid_keys
        For an unknown mapping key (``field`` then names the key's parent): the key and the
        keys that are valid there, to suggest the closest one.
    """

    def __init__(
        self,
        field: str,
        problem: str = "",
        *,
        unknown_key: object = None,
        valid_keys: Sequence[str] = (),
    ):
        self.field = field
        self.problem = problem
        self.unknown_key = unknown_key
        self.valid_keys = tuple(valid_keys)
        super().__init__(f"{field}: {problem}")


def describe_value(value: object) -> str:
    """Short ``repr`` of an offending value for an error message."""
    text = repr(value)
    if len(text) > _MAX_VALUE_CHARS:
        text = text[: _MAX_VALUE_CHARS - 5] + " ...]"
    return text


def join_path(*parts: object) -> str:
    """Dotted field path from location parts: ``('initial', 'eta', 2)`` -> ``initial.eta[2]``."""
    path = ""
    for part in parts:
        if part == "" or part is None:
            continue
        if isinstance(part, int):
            path += f"[{part}]"
        else:
            path = f"{path}.{part}" if path else str(part)
    return path


def unknown_key_message(key: object, parent: str, valid_keys: Sequence[str]) -> str:
    """``unknown key 'outr' at top level; did you mean 'outer'?`` (closest key by difflib).

    Below the top level the message starts with the key's path, like every other message:
    ``outer.Ncc: unknown key 'Ncc' in outer; did you mean 'Nc'?``.
    """
    if parent:
        message = f"{join_path(parent, str(key))}: unknown key {describe_value(key)} in {parent}"
    else:
        message = f"unknown key {describe_value(key)} at top level"
    close = difflib.get_close_matches(str(key), list(valid_keys), n=1, cutoff=0.6)
    if close:
        return f"{message}; did you mean {close[0]!r}?"
    return f"{message}; valid keys: {', '.join(valid_keys)}"


def _models_in(annotation: object) -> list[type[BaseModel]]:
    """The pydantic model classes an annotation can hold (through Optional, tuple, list)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    origin = typing.get_origin(annotation)
    if origin is None:
        return []
    if origin is typing.Annotated:
        return _models_in(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType, tuple, list):
        found: list[type[BaseModel]] = []
        for arg in typing.get_args(annotation):
            found.extend(_models_in(arg))
        return found
    return []


def _keys_of(model: type[BaseModel]) -> dict[str, str]:
    """Map of the keys a model accepts in a mapping (its aliases) to attribute names."""
    return {(info.alias or name): name for name, info in model.model_fields.items()}


def _model_at(root: type[BaseModel], loc: Sequence[int | str]) -> type[BaseModel] | None:
    """The model class validating the mapping found at ``loc`` below ``root``."""
    model: type[BaseModel] | None = root
    for part in loc:
        if model is None:
            return None
        if isinstance(part, int):
            continue
        name = _keys_of(model).get(part)
        if name is None:
            return None
        candidates = _models_in(model.model_fields[name].annotation)
        model = candidates[0] if candidates else None
    return model


def _describe_error(
    error: ErrorDetails, root: type[BaseModel], lengths: dict[tuple[int | str, ...], int]
) -> tuple[str, str]:
    """(field path, message) for one pydantic error.

    ``lengths`` maps the location of a fixed-length list that was too short to the length
    it needs (pydantic reports each missing item separately).
    """
    loc = tuple(error["loc"])
    kind = error["type"]
    if kind == "missing" and loc and isinstance(loc[-1], int):
        path = join_path(*loc[:-1])
        given = error["input"]
        count = len(given) if isinstance(given, list | tuple) else 0
        return path, (
            f"{path}: expected {lengths[loc[:-1]]} values, got {count} ({describe_value(given)})"
        )
    if kind == "too_long":
        path = join_path(*loc)
        expected = (error.get("ctx") or {}).get("max_length")
        return path, (
            f"{path}: expected {expected} values, got {len(error['input'])} "
            f"({describe_value(error['input'])})"
        )
    if kind == "invalid_key":
        parent = join_path(*loc[:-1])
        where = f"in {parent}" if parent else "at top level"
        return parent, f"key {describe_value(loc[-1])} {where} is not a name; keys are strings"
    if kind == "extra_forbidden":
        parent_loc, key = loc[:-1], loc[-1]
        parent = join_path(*parent_loc)
        model = _model_at(root, parent_loc)
        valid = list(_keys_of(model)) if model is not None else []
        return join_path(*loc), unknown_key_message(key, parent, valid)
    if kind == "value_error":
        cause = (error.get("ctx") or {}).get("error")
        if isinstance(cause, InvalidField):
            if cause.unknown_key is not None:
                parent = join_path(*loc, cause.field)
                path = join_path(parent, str(cause.unknown_key))
                return path, unknown_key_message(cause.unknown_key, parent, cause.valid_keys)
            path = join_path(*loc, cause.field)
            return path, f"{path}: {cause.problem}"
        path = join_path(*loc)
        text = str(cause) if cause is not None else error["msg"]
        return path, f"{path}: {text}" if path else text
    path = join_path(*loc)
    label = path or "scenario"
    if kind == "missing":
        return path, f"{label}: required field is missing"
    got = f"{type(error['input']).__name__} {describe_value(error['input'])}"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return path, f"{label}: expected a mapping of keys to values, got {got}"
    if kind in ("tuple_type", "list_type"):
        return path, f"{label}: expected a list of values, got {got}"
    message = error["msg"][0].lower() + error["msg"][1:]
    return path, f"{label}: {message} (got {describe_value(error['input'])})"


def from_validation_error(
    exc: ValidationError, root: type[BaseModel], source: str | None = None
) -> ScenarioError:
    """Translate a pydantic validation error into one :class:`ScenarioError`.

    The first problem is the message; an unknown key is reported before anything else
    because it usually explains the rest (a misspelt key also leaves a field missing).
    The paths of further problems are appended so none is silently hidden.

    Parameters
    ----------
    exc
        The validation error raised while validating ``root``.
    root
        The model class that was validated (used to list the valid keys of a section).
    source
        File path or builtin name the scenario came from.
    """
    errors = exc.errors()
    errors.sort(key=lambda e: 0 if e["type"] == "extra_forbidden" else 1)
    lengths: dict[tuple[int | str, ...], int] = {}
    for error in errors:
        loc = tuple(error["loc"])
        if error["type"] == "missing" and loc and isinstance(loc[-1], int):
            lengths[loc[:-1]] = max(lengths.get(loc[:-1], 0), loc[-1] + 1)
    described = [_describe_error(e, root, lengths) for e in errors]
    path, message = described[0]
    others: list[str] = []
    for other_path, _ in described[1:]:
        if other_path not in others and other_path != path:
            others.append(other_path or "scenario")
    if others:
        message += f" (also invalid: {', '.join(others)})"
    return ScenarioError(message, field=path or None, source=source)
