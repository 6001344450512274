"""The vehicle, its model errors, the environment and the reference path: the scenario
sections ``vehicle``, ``uncertainty``, ``disturbance`` and ``reference``.

Each section builds the object it describes (:meth:`VehicleConfig.parameters`,
:meth:`ReferenceConfig.reference`); docs/scenario.md documents every field.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from typing import Annotated, Any, Literal

from pydantic import (
    ConfigDict,
    Field,
    Strict,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from auvdmpc.config.errors import InvalidField, describe_value, join_path
from auvdmpc.config.fields import (
    NonNegativeReal,
    PositiveReal,
    Real,
    Section,
    StrictBool,
    Vec3,
    field_error,
)
from auvdmpc.reference import Helix, Lemniscate, Line, Waypoints
from auvdmpc.vehicle import PRESETS, VehicleParameters, preset

# -- vehicle and model uncertainty ---------------------------------------------------------
_VEHICLE_FIELDS = tuple(f.name for f in dataclasses.fields(VehicleParameters))
_VEHICLE_HINTS = typing.get_type_hints(VehicleParameters)
_OVERRIDE_CONFIG = ConfigDict(strict=True, allow_inf_nan=False)


def _override_value(key: str, value: object) -> object:
    """Type-check one vehicle override against the VehicleParameters field type."""
    candidate = tuple(value) if isinstance(value, list) else value
    items = typing.get_args(_VEHICLE_HINTS[key])
    fixed_length = typing.get_origin(_VEHICLE_HINTS[key]) is tuple and Ellipsis not in items
    if fixed_length and isinstance(candidate, tuple) and len(candidate) != len(items):
        raise InvalidField(
            key, f"expected {len(items)} values, got {len(candidate)} ({describe_value(value)})"
        )
    adapter: TypeAdapter[Any] = TypeAdapter(_VEHICLE_HINTS[key], config=_OVERRIDE_CONFIG)
    try:
        return adapter.validate_python(candidate)
    except ValidationError as exc:
        first = exc.errors()[0]
        raise InvalidField(
            join_path(key, *first["loc"]),
            f"{first['msg'][0].lower()}{first['msg'][1:]} (got {describe_value(value)})",
        ) from None


class VehicleConfig(Section):
    """The vehicle model, eqs. (1)-(4): a shipped preset with optional overrides."""

    preset: str = Field(
        default="torpedo",
        description="Shipped parameter set, a key of auvdmpc.vehicle.PRESETS (torpedo, "
        "remus100); torpedo is the default vehicle of docs/decisions.md 'Vehicle'.",
    )
    overrides: dict[str, Any] = Field(
        default_factory=dict,
        description="Replacements of any auvdmpc.vehicle.VehicleParameters field, "
        "validated by building the parameters.",
    )

    @field_validator("preset")
    @classmethod
    def _shipped(cls, name: str) -> str:
        """Only the presets of auvdmpc.vehicle.PRESETS."""
        if name not in PRESETS:
            raise ValueError(f"unknown preset {name!r}; allowed: {', '.join(sorted(PRESETS))}")
        return name

    @field_validator("overrides", mode="after")
    @classmethod
    def _build_parameters(cls, overrides: dict[str, Any], info: ValidationInfo) -> dict[str, Any]:
        """Build the VehicleParameters once; store each override in its normalised form."""
        for key in overrides:
            if key not in _VEHICLE_FIELDS:
                raise InvalidField("", unknown_key=key, valid_keys=_VEHICLE_FIELDS)
        typed = {key: _override_value(key, value) for key, value in overrides.items()}
        if "preset" not in info.data:
            return typed
        try:
            params = preset(info.data["preset"]).with_changes(**typed)
        except ValueError as exc:
            raise field_error(exc) from None
        return {key: getattr(params, key) for key in typed}

    def parameters(self) -> VehicleParameters:
        """The nominal VehicleParameters: the preset with the overrides applied."""
        return preset(self.preset).with_changes(**self.overrides)


class UncertaintyConfig(Section):
    """True plant versus the nominal model the controllers know (Section 4, eq. (4))."""

    kind: Literal["none", "scale", "random"] = Field(
        default="scale",
        description="none: plant = nominal; scale: plant M, C, D = scale x nominal; random: "
        "independent uniform errors on every coefficient, drawn from the seed.",
    )
    scale: PositiveReal = Field(
        default=0.8,
        description="Plant/nominal ratio of M, C and D for kind 'scale' (Section 4: 0.8).",
    )
    random_relative: Annotated[float, Strict(), Field(ge=0, lt=1, allow_inf_nan=False)] = Field(
        default=0.2, description="Half-width of the relative errors for kind 'random' (+-20 %)."
    )


# -- environment ---------------------------------------------------------------------------
class CurrentConfig(Section):
    """Ocean current in the earth frame, entering through the relative velocity."""

    kind: Literal["none", "constant", "gauss_markov"] = Field(
        default="none",
        description="none, a constant current, or a first-order Gauss-Markov current.",
    )
    velocity: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="Earth-frame current [m/s]: the constant value, or the Gauss-Markov mean.",
    )
    time_constant: PositiveReal = Field(
        default=60.0, description="Gauss-Markov correlation time [s]."
    )
    sigma: NonNegativeReal = Field(
        default=0.05, description="Gauss-Markov stationary standard deviation per axis [m/s]."
    )


class SensorNoiseConfig(Section):
    """White measurement noise added to what the controllers and observers see."""

    position_sigma: NonNegativeReal = Field(
        default=0.0, description="Standard deviation of the x, y, z measurement [m] (USBL-like)."
    )
    attitude_sigma: NonNegativeReal = Field(
        default=0.0, description="Standard deviation of the theta, psi measurement [rad]."
    )
    velocity_sigma: NonNegativeReal = Field(
        default=0.0, description="Standard deviation of the nu measurement [m/s, rad/s]."
    )


class DisturbanceConfig(Section):
    """External disturbance tau_c of eq. (4)."""

    paper: StrictBool = Field(default=True, description="Apply the disturbance of eq. (65).")
    paper_gain: NonNegativeReal = Field(default=1.0, description="Factor multiplying eq. (65).")
    current: CurrentConfig = Field(
        default_factory=CurrentConfig, description="Ocean current (docs/decisions.md 'Vehicle')."
    )
    sensor_noise: SensorNoiseConfig = Field(
        default_factory=SensorNoiseConfig, description="Measurement noise."
    )


# -- reference -----------------------------------------------------------------------------
# Each block is checked by building the auvdmpc.reference object it describes, so a block
# that validates here is one the reference module accepts (vertical tangents, coinciding
# waypoints, corner radii too large for a segment, ... are its rules).
class HelixConfig(Section):
    """Helix of eq. (66): x = x0 + R cos(omega t), y = y0 + R sin(omega t), z = z0 + z_rate t."""

    radius: PositiveReal = Field(default=30.0, description="Radius R [m].")
    omega: Real = Field(
        default=0.005 * math.pi,
        description="Angular rate [rad/s], non-zero (negative turns clockwise from above).",
    )
    z0: Real = Field(default=-3.0, description="z at t = 0 [m].")
    z_rate: Real = Field(default=-0.05, description="Vertical rate dz/dt [m/s].")
    x0: Real = Field(default=0.0, description="Centre x [m].")
    y0: Real = Field(default=0.0, description="Centre y [m].")

    @model_validator(mode="after")
    def _buildable(self) -> HelixConfig:
        """Valid exactly when the reference module accepts the block."""
        self.reference()
        return self

    def reference(self) -> Helix:
        """The :class:`auvdmpc.reference.Helix` of this block."""
        try:
            return Helix(**self.model_dump())
        except ValueError as exc:
            raise field_error(exc, strip="helix.") from None


class LineConfig(Section):
    """Straight line at constant velocity: p(t) = start + velocity t."""

    start: Vec3 = Field(description="Position at t = 0 [m], earth frame.")
    velocity: Vec3 = Field(
        description="Constant earth-frame velocity [m/s], with a horizontal part."
    )

    @model_validator(mode="after")
    def _buildable(self) -> LineConfig:
        """Valid exactly when the reference module accepts the block."""
        self.reference()
        return self

    def reference(self) -> Line:
        """The :class:`auvdmpc.reference.Line` of this block."""
        try:
            return Line(start=self.start, velocity=self.velocity)
        except ValueError as exc:
            raise field_error(exc, strip="line.") from None


class LemniscateConfig(Section):
    """Horizontal figure eight (lemniscate of Gerono) at constant depth.

    x = x_c + a sin(omega t), y = y_c + (a / 2) sin(2 omega t), z = z_c.
    """

    a: PositiveReal = Field(description="Half-width along x [m].")
    omega: Real = Field(description="Rate [rad/s], non-zero; period 2 pi / |omega|.")
    center: Vec3 = Field(description="Centre [x_c, y_c, z_c] [m], earth frame.")

    @model_validator(mode="after")
    def _buildable(self) -> LemniscateConfig:
        """Valid exactly when the reference module accepts the block."""
        self.reference()
        return self

    def reference(self) -> Lemniscate:
        """The :class:`auvdmpc.reference.Lemniscate` of this block."""
        try:
            return Lemniscate(a=self.a, omega=self.omega, center=self.center)
        except ValueError as exc:
            raise field_error(exc, strip="lemniscate.") from None


class WaypointsConfig(Section):
    """Waypoints joined by straight segments with blended corners, at constant speed."""

    points: tuple[Vec3, ...] = Field(
        description="Waypoints [[x, y, z], ...] [m], earth frame, at least two."
    )
    speed: PositiveReal = Field(default=0.5, description="Speed along the path [m/s].")
    corner_radius: PositiveReal = Field(
        default=5.0, description="Radius of the equivalent corner arcs [m]."
    )

    @model_validator(mode="after")
    def _buildable(self) -> WaypointsConfig:
        """Valid exactly when the reference module accepts the block."""
        self.reference()
        return self

    def reference(self) -> Waypoints:
        """The :class:`auvdmpc.reference.Waypoints` of this block."""
        try:
            return Waypoints(points=self.points, speed=self.speed, corner_radius=self.corner_radius)
        except ValueError as exc:
            raise field_error(exc, strip="waypoints.") from None


class ReferenceConfig(Section):
    """Trajectory of the virtual leader eta_r (eq. (66) by default).

    Only the block named by ``kind`` is used; blocks of other kinds may stay in the file
    (handy when switching kinds in a sweep).
    """

    kind: Literal["helix", "line", "lemniscate", "waypoints"] = Field(
        default="helix", description="Which reference block is used."
    )
    helix: HelixConfig = Field(default_factory=HelixConfig, description="Eq. (66).")
    line: LineConfig | None = Field(default=None, description="Required when kind is 'line'.")
    lemniscate: LemniscateConfig | None = Field(
        default=None, description="Required when kind is 'lemniscate'."
    )
    waypoints: WaypointsConfig | None = Field(
        default=None, description="Required when kind is 'waypoints'."
    )

    @model_validator(mode="after")
    def _selected_present(self) -> ReferenceConfig:
        """The block of the selected kind must be given."""
        if getattr(self, self.kind) is None:
            raise InvalidField(
                self.kind, f"required when reference.kind is {self.kind!r}, got null/missing"
            )
        return self

    def reference(self) -> Helix | Line | Lemniscate | Waypoints:
        """The reference object (``auvdmpc.reference``) of the selected kind."""
        block: HelixConfig | LineConfig | LemniscateConfig | WaypointsConfig | None = getattr(
            self, self.kind
        )
        if block is None:  # model_construct skips the validator that requires the block
            raise ValueError(f"reference.{self.kind}: required when kind is {self.kind!r}")
        return block.reference()
