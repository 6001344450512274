"""The scenario's ``navigation`` section: sensors and navigation filter of every AUV.

Off by default (``enabled: false``): the controllers and observers then see the true state,
or the truth plus the white noise of ``disturbance.sensor_noise`` and ``faults.sensing``,
exactly as before. With ``enabled: true`` every vehicle sees the estimate of its own
navigation filter (docs/navigation.md). Each block maps onto a settings dataclass of
:mod:`auvdmpc.navigation` (:func:`auvdmpc.sim.navigation.navigation_settings`); the
defaults are those dataclasses' (``tests/test_navigation_sim.py`` holds them equal).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, Strict, model_validator

from auvdmpc.config.errors import InvalidField
from auvdmpc.config.fields import (
    DIVISION_TOLERANCE,
    NonNegativeReal,
    PositiveReal,
    Section,
    StrictBool,
)

DropoutProbability = Annotated[float, Strict(), Field(ge=0, lt=1, allow_inf_nan=False)]
Window = tuple[NonNegativeReal, NonNegativeReal]

_DEG = 0.008726646259971648  # 0.5 deg in rad


class _Timing(Section):
    """Rate, latency and dropouts shared by every sensor block."""

    latency: NonNegativeReal = Field(
        default=0.0,
        description="Delay from a sample's instant to its arrival at the filter [s] (rounded "
        "to the plant step); a delayed position fix updates the position it measured.",
    )
    dropout_probability: DropoutProbability = Field(
        default=0.0, description="Probability that a sample is lost (per sample and AUV)."
    )
    outages: list[Window] = Field(
        default_factory=list,
        description="[start, end] windows [s] in which every AUV loses this sensor "
        "(a DVL without bottom lock, a USBL out of reach).",
    )

    @model_validator(mode="after")
    def _windows(self) -> _Timing:
        """Every outage has positive length."""
        for k, (start, end) in enumerate(self.outages):
            if end <= start:
                raise InvalidField(
                    f"outages[{k}]", f"[{start:g}, {end:g}]; allowed: [start, end] with end > start"
                )
        return self

    def check_plant_step(self, name: str, plant_step: float) -> None:
        """1/rate must be a whole number of plant steps (InvalidField naming ``name``.rate)."""
        rate = float(getattr(self, "rate"))  # noqa: B009 - every sensor block defines it
        period = 1.0 / (rate * plant_step)
        if round(period) < 1 or abs(period - round(period)) > DIVISION_TOLERANCE * period:
            raise InvalidField(
                f"navigation.{name}.rate",
                f"{rate:g} Hz is {period:g} plant steps of {plant_step:g} s; allowed: a rate "
                "whose period 1/rate is a whole number of plant steps",
            )


class DvlConfig(_Timing):
    """Doppler velocity log: the body velocity (u, v, w)."""

    rate: PositiveReal = Field(default=5.0, description="Samples per second [Hz].")
    sigma: NonNegativeReal = Field(default=0.01, description="Noise on u, v, w [m/s].")


class AhrsConfig(_Timing):
    """Attitude and heading reference: theta, psi and the gyro rates q, r."""

    rate: PositiveReal = Field(default=20.0, description="Samples per second [Hz].")
    sigma: NonNegativeReal = Field(default=_DEG, description="Noise on theta, psi [rad] (0.5 deg).")
    rate_sigma: NonNegativeReal = Field(default=1e-3, description="Noise on q, r [rad/s].")


class DepthConfig(_Timing):
    """Pressure depth sensor: z."""

    rate: PositiveReal = Field(default=5.0, description="Samples per second [Hz].")
    sigma: NonNegativeReal = Field(default=0.05, description="Noise on z [m].")


class FixConfig(_Timing):
    """USBL or LBL position fix: x, y, z."""

    rate: PositiveReal = Field(default=1.0, description="Fixes per second [Hz].")
    sigma: NonNegativeReal = Field(default=0.5, description="Noise on x, y, z [m].")
    latency: NonNegativeReal = Field(
        default=0.5,
        description="Delay of a fix [s], at most its period 1/rate (rounded to the plant step).",
    )

    @model_validator(mode="after")
    def _one_fix_in_flight(self) -> FixConfig:
        """The filter holds one delayed fix at a time (docs/decisions.md "Navigation")."""
        if self.latency > (1.0 + DIVISION_TOLERANCE) / self.rate:
            raise InvalidField(
                "latency",
                f"{self.latency:g} s is longer than the fix period 1/rate = {1.0 / self.rate:g} s;"
                " allowed: latency <= 1/rate",
            )
        return self


class FilterConfig(Section):
    """Process noise (densities per sqrt(s)) and prior of the filter (docs/navigation.md).

    The defaults are derived from the models (docs/decisions.md "Navigation consistency
    and speed").
    """

    position_noise: NonNegativeReal = Field(default=1e-4, description="m/sqrt(s)")
    attitude_noise: NonNegativeReal = Field(default=1e-5, description="rad/sqrt(s)")
    velocity_noise: NonNegativeReal = Field(default=1e-4, description="(m/s)/sqrt(s)")
    rate_noise: NonNegativeReal = Field(default=1e-5, description="(rad/s)/sqrt(s)")
    force_noise: NonNegativeReal = Field(
        default=0.15, description="Random walk of the disturbance forces, N/sqrt(s)"
    )
    moment_noise: NonNegativeReal = Field(
        default=0.05, description="... of the disturbance moments, N m/sqrt(s)"
    )
    force_model_uncertainty: NonNegativeReal = Field(
        default=0.25,
        description="kappa: disturbance variance (kappa * change of tau)^2 added per period",
    )
    initial_position_std: PositiveReal = Field(
        default=0.5, description="Prior standard deviation of x, y, z [m]."
    )
    initial_attitude_std: PositiveReal = Field(default=0.01, description="... of theta, psi [rad].")
    initial_velocity_std: PositiveReal = Field(default=0.02, description="... of u, v, w [m/s].")
    initial_rate_std: PositiveReal = Field(default=0.005, description="... of q, r [rad/s].")
    initial_force_std: PositiveReal = Field(
        default=20.0, description="... of the disturbance forces [N]."
    )
    initial_moment_std: PositiveReal = Field(
        default=5.0, description="... of the disturbance moments [N m]."
    )


class NavigationConfig(Section):
    """Sensors and navigation filter of every AUV (off by default)."""

    enabled: StrictBool = Field(
        default=False,
        description="Each vehicle's agent, observer and controllers see its filter's "
        "estimate instead of the true state.",
    )
    dvl: DvlConfig | None = Field(default_factory=DvlConfig, description="DVL, or null.")
    ahrs: AhrsConfig | None = Field(default_factory=AhrsConfig, description="AHRS, or null.")
    depth: DepthConfig | None = Field(default_factory=DepthConfig, description="Depth, or null.")
    fix: FixConfig | None = Field(default_factory=FixConfig, description="USBL/LBL, or null.")
    filter: FilterConfig = Field(default_factory=FilterConfig, description="Filter tuning.")
    bound_sigmas: NonNegativeReal = Field(
        default=2.7955,
        description="k of the position bound k sqrt(tr P_pos) a vehicle adds to its collision "
        "margins and reports to the others (2.7955: 95 % of an isotropic 3-D error).",
    )

    def check_scenario(self, plant_step: float, white_noise_sensing: bool) -> None:
        """Checks against the rest of the scenario (InvalidField naming the field).

        Only when enabled: every sensor's period is a whole number of plant steps, and the
        white-noise sensor model (``disturbance.sensor_noise``, ``faults.sensing``) is not
        also switched on, since a vehicle with a navigation filter sees its estimate.
        """
        if not self.enabled:  # the sensors are not built: nothing to check
            return
        if white_noise_sensing:
            raise InvalidField(
                "navigation.enabled",
                "true together with disturbance.sensor_noise or faults.sensing; allowed: one "
                "sensor model (the navigation filter replaces the white-noise measurements)",
            )
        for name in ("dvl", "ahrs", "depth", "fix"):
            block: _Timing | None = getattr(self, name)
            if block is not None:
                block.check_plant_step(name, plant_step)


__all__ = [
    "AhrsConfig",
    "DepthConfig",
    "DvlConfig",
    "FilterConfig",
    "FixConfig",
    "NavigationConfig",
]
