"""The scenario's ``faults`` section: network, sensor, actuator and numerical faults.

Everything is off by default (the paper has none); docs/faults.md says what each fault
does and how it is tested. :mod:`auvdmpc.sim.build` maps these sections onto the
simulator's fault models.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import ConfigDict, Field, Strict, model_validator

from auvdmpc.config.errors import InvalidField
from auvdmpc.config.fields import (
    Count,
    NonNegativeInt,
    NonNegativeReal,
    Probability,
    Section,
    StrictBool,
)


class LinkDownFault(Section):
    """A communication link that stops at a given time."""

    model_config = ConfigDict(populate_by_name=True)

    from_: NonNegativeInt = Field(
        alias="from", description="Sending AUV (1-based); 0 is the virtual leader."
    )
    to: Count = Field(description="Listening AUV (1-based).")
    at: NonNegativeReal = Field(description="Time the link goes down [s].")


class CommFaults(Section):
    """Faults of the communication network (Section 2.2), applied to every directed link."""

    loss_probability: Probability = Field(
        default=0.0,
        description="Long-run fraction of the messages lost on every link (the leader's "
        "included), in [0, 1].",
    )
    burst_length: Count = Field(
        default=1,
        description="Messages lost in a row once a loss starts (1: independent losses).",
    )
    delay_periods: NonNegativeInt = Field(
        default=0, description="Controller periods every message is delayed."
    )
    link_down: tuple[LinkDownFault, ...] = Field(
        default=(), description="Links that stop: [{from, to, at}, ...]."
    )
    stale_extrapolation: Literal["hold", "linear", "mission"] = Field(
        default="linear",
        description="How a receiver continues a stale plan (a neighbour's older than one "
        "period, the leader's older than the current one) past its last sample: hold it, "
        "continue its last increment, or move it along the mission (docs/communication.md "
        "'Extrapolation along the mission'); fresh plans always hold (docs/decisions.md "
        "'Communication').",
    )


class DropoutFault(Section):
    """An interval without position fixes."""

    start: NonNegativeReal = Field(description="Start of the dropout [s].")
    end: NonNegativeReal = Field(description="End of the dropout [s], > start.")
    auv: Count | None = Field(
        default=None, description="AUV (1-based) that loses its fixes; null: every AUV."
    )
    mode: Literal["hold", "dead_reckoning"] = Field(
        default="hold",
        description="hold: the last valid fix is reported; dead_reckoning: it is propagated "
        "with the measured velocity and attitude (eq. (3)).",
    )

    @model_validator(mode="after")
    def _ordered(self) -> DropoutFault:
        """A dropout has positive length."""
        if self.end <= self.start:
            raise InvalidField(
                "end", f"{self.end:g} is not after start = {self.start:g}; allowed: end > start"
            )
        return self


class SensingFaults(Section):
    """Faults of the navigation sensors."""

    position_sigma: NonNegativeReal = Field(
        default=0.0,
        description="Extra position noise [m] (USBL-like), added in quadrature to "
        "disturbance.sensor_noise.",
    )
    velocity_sigma: NonNegativeReal = Field(
        default=0.0,
        description="Extra velocity noise [m/s, rad/s], added in quadrature to "
        "disturbance.sensor_noise.",
    )
    dropout: DropoutFault | None = Field(default=None, description="Position dropout, or null.")


class DegradeFault(Section):
    """An actuator that loses part of its authority."""

    auv: Count = Field(description="AUV (1-based).")
    dof: Annotated[int, Strict(), Field(ge=0, le=4)] = Field(
        description="Index into tau = [X, Y, Z, M, N] (0..4, as the results' dof)."
    )
    fraction: Probability = Field(
        description="Remaining fraction of both force bounds tau_min, tau_max of (39) for "
        "this dof, in [0, 1]; the plant clips the commanded force to them."
    )
    at: NonNegativeReal = Field(description="Time of the degradation [s].")
    controller_told: StrictBool = Field(
        default=False,
        description="Whether the controller is given the reduced bounds (else it keeps "
        "commanding up to the nominal ones).",
    )


class StopFault(Section):
    """An AUV whose actuators all stop: it drifts, and broadcasts its sensed pose."""

    auv: Count = Field(description="AUV (1-based).")
    at: NonNegativeReal = Field(description="Time of the stop [s].")


class ActuationFaults(Section):
    """Faults of the actuators."""

    degrade: tuple[DegradeFault, ...] = Field(
        default=(), description="[{auv, dof, fraction, at, controller_told}, ...]."
    )
    stop: tuple[StopFault, ...] = Field(default=(), description="[{auv, at}, ...].")


class QPFailureFault(Section):
    """A forced QP failure (the controller must fall back to its shifted plan)."""

    auv: Count = Field(description="AUV (1-based).")
    period: NonNegativeInt = Field(description="Controller period index (0-based).")


class NumericalFaults(Section):
    """Forced numerical failures."""

    fail_qp_at: tuple[QPFailureFault, ...] = Field(
        default=(), description="[{auv, period}, ...]: QPs reported failed."
    )


class Faults(Section):
    """Injected faults; everything is off by default (the paper has none)."""

    comm: CommFaults = Field(default_factory=CommFaults, description="Network faults.")
    sensing: SensingFaults = Field(default_factory=SensingFaults, description="Sensor faults.")
    actuation: ActuationFaults = Field(
        default_factory=ActuationFaults, description="Actuator faults."
    )
    numerical: NumericalFaults = Field(
        default_factory=NumericalFaults, description="Numerical faults."
    )
