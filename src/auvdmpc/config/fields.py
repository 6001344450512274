"""Value types, limits and the base model every scenario section is built on.

The annotated types (``Real``, ``PositiveReal``, ``Count``, ...) make pydantic reject
non-finite numbers and silent conversions; :class:`Section` forbids unknown keys and makes
every section immutable; :func:`field_error` and :func:`check_bounds` report the field
path, the bad value and what is allowed (:class:`~auvdmpc.config.errors.InvalidField`).
"""

from __future__ import annotations

import re
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict

from auvdmpc.config.errors import InvalidField

# -- value types ---------------------------------------------------------------------------
Real = Annotated[float, Strict(), Field(allow_inf_nan=False)]
PositiveReal = Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False)]
NonNegativeReal = Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)]
Probability = Annotated[float, Strict(), Field(ge=0, le=1, allow_inf_nan=False)]
LaguerrePole = Annotated[float, Strict(), Field(ge=0, lt=1, allow_inf_nan=False)]
Count = Annotated[int, Strict(), Field(ge=1)]
NonNegativeInt = Annotated[int, Strict(), Field(ge=0)]
Bit = Annotated[int, Strict(), Field(ge=0, le=1)]
StrictBool = Annotated[bool, Strict()]
Vec3 = tuple[Real, Real, Real]
Vec5 = tuple[Real, Real, Real, Real, Real]
PositiveVec5 = tuple[PositiveReal, PositiveReal, PositiveReal, PositiveReal, PositiveReal]
CountVec5 = tuple[Count, Count, Count, Count, Count]
PoleVec5 = tuple[LaguerrePole, LaguerrePole, LaguerrePole, LaguerrePole, LaguerrePole]
Interval = tuple[Real, Real]

ObserverKind = Literal["fteso", "eso", "fteso68"]

#: Component names used in messages, in the order of the 5-vectors.
NU_COMPONENTS = ("u", "v", "w", "q", "r")
TAU_COMPONENTS = ("X", "Y", "Z", "M", "N")

#: Largest plant (and observer) step: docs/decisions.md "Observers" measured a 4 N oscillation at
#: 0.05 s and divergence at 0.1 s with the Table 1 gains; 0.02 s still converged.
MAX_PLANT_STEP = 0.02

#: Relative tolerance of "the plant step divides the controller period".
DIVISION_TOLERANCE = 1e-9

#: The diamond of Section 4 is defined for four vehicles.
DIAMOND_SIZE = 4

BACKEND_PATTERN = re.compile(r"daqp|cvxpy|qpsolvers:[A-Za-z0-9_]+")
NAME_PATTERN = re.compile(r"[^\x00-\x1f\x7f]+")


class Section(BaseModel):
    """Common configuration: unknown keys rejected, immutable, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def field_error(exc: ValueError, strip: str = "") -> InvalidField:
    """An InvalidField from a layer-0 ValueError whose message starts with a field path.

    The model modules name the field in front of their messages (``formation.offsets: ...``,
    ``mass: ...``, ``helix.omega: ...``); ``strip`` removes the part of that path the raising
    model already has in its location. A message without a path is reported at the model.
    """
    text = str(exc)
    head, sep, rest = text.partition(": ")
    if sep and re.fullmatch(r"[A-Za-z_][\w.\[\]]*", head):
        return InvalidField(head.removeprefix(strip), rest)
    return InvalidField("", text)


def check_bounds(
    lower_name: str,
    lower: tuple[float, ...],
    upper_name: str,
    upper: tuple[float, ...],
    components: tuple[str, ...],
) -> None:
    """Check ``lower <= 0 <= upper`` component-wise (so zero is always feasible)."""
    for p, (lo, hi) in enumerate(zip(lower, upper, strict=True)):
        where = f"[{p}] ({components[p]})"
        if lo > hi:
            raise InvalidField(
                lower_name,
                f"{lower_name}{where} = {lo:g} is above {upper_name}{where} = {hi:g}; "
                f"allowed: {lower_name} <= {upper_name} in every component",
            )
        if lo > 0:
            raise InvalidField(
                lower_name,
                f"{lower_name}{where} = {lo:g} is above 0; allowed: {lower_name} <= 0 so that "
                "zero (no change, or rest at k = 0) is feasible",
            )
        if hi < 0:
            raise InvalidField(
                upper_name,
                f"{upper_name}{where} = {hi:g} is below 0; allowed: {upper_name} >= 0 so that "
                "zero (no change, or rest at k = 0) is feasible",
            )
