"""The scenario's ``comm`` section: the link between the vehicles (docs/communication.md).

The default is today's exchange (an ideal channel, raw plans, every period), which keeps
every result bit for bit; :meth:`CommConfig.settings` builds the
:class:`auvdmpc.comm.exchange.CommSettings` of a run.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from auvdmpc.comm.channel import AcousticSettings, ChannelKind, Mac
from auvdmpc.comm.codec import CodecSettings
from auvdmpc.comm.exchange import CommSettings
from auvdmpc.comm.trigger import TriggerSettings
from auvdmpc.config.errors import InvalidField
from auvdmpc.config.fields import (
    Count,
    NonNegativeInt,
    NonNegativeReal,
    PositiveReal,
    Probability,
    Section,
    StrictBool,
    Vec3,
)
from auvdmpc.scheme import Scheme

#: Tag of the channel's random stream (independent of the scenario's other streams).
_COMM_STREAM = 0x0AC0


class AcousticConfig(Section):
    """An acoustic modem link (:class:`auvdmpc.comm.channel.AcousticSettings`)."""

    bit_rate: PositiveReal = Field(default=500.0, description="Bits per second on the wire.")
    header_bits: NonNegativeInt = Field(
        default=64, description="Per-packet overhead (preamble, modem header), bits."
    )
    guard_time: NonNegativeReal = Field(
        default=0.1, description="Silence after every packet in its slot [s]."
    )
    max_payload: Count = Field(default=32, description="Bytes of frame one packet carries.")
    sound_speed: PositiveReal = Field(default=1500.0, description="Speed of sound [m/s].")
    max_range: NonNegativeReal = Field(
        default=150.0, description="Range of the TDMA propagation guard [m]."
    )
    mac: Literal["tdma", "aloha"] = Field(default="tdma", description="Medium access.")
    slot: PositiveReal | None = Field(
        default=None, description="TDMA slot [s]; null: packet + guard + max_range / c."
    )
    order: tuple[Count, ...] | None = Field(
        default=None,
        description="TDMA slot order, 1-based AUVs (N + 1: the surface node); null: 1..N.",
    )
    loss_probability: Probability = Field(default=0.0, description="Independent packet loss.")
    burst_enter: Probability = Field(
        default=0.0, description="Gilbert-Elliott: chance per packet of entering a loss burst."
    )
    burst_leave: Probability = Field(
        default=1.0, description="Gilbert-Elliott: chance per packet of leaving a burst."
    )
    loss_range: tuple[NonNegativeReal, NonNegativeReal] | None = Field(
        default=None,
        description="[start, end] m: loss rises linearly from 0 at start to 1 at end.",
    )
    bit_error_rate: Probability = Field(default=0.0, description="Bit flips per bit.")
    surface_node: StrictBool = Field(
        default=False,
        description="A surface node broadcasts the leader's reference in its own slot; "
        "false: the reference is the mission loaded before the dive.",
    )
    surface_position: Vec3 = Field(default=(0.0, 0.0, 0.0), description="Surface node [m].")


class TriggerConfig(Section):
    """Event-triggered broadcasting (:class:`auvdmpc.comm.trigger.TriggerSettings`)."""

    threshold: NonNegativeReal = Field(
        default=0.0,
        description="Send when the receivers' copy of the positions is off by more [m]; "
        "0: every opportunity (periodic).",
    )
    max_silence: Count = Field(default=20, description="Periods after which a plan is sent.")


class CommConfig(Section):
    """The link between the vehicles; default: the ideal channel of the paper."""

    channel: Literal["ideal", "acoustic"] = Field(default="ideal", description="Channel kind.")
    encode: StrictBool = Field(
        default=False,
        description="Ideal channel: send codec frames, not float64 plans (acoustic: always).",
    )
    acoustic: AcousticConfig = Field(
        default_factory=AcousticConfig, description="The acoustic channel (channel: acoustic)."
    )
    trigger: TriggerConfig = Field(
        default_factory=TriggerConfig, description="When a vehicle sends its plan."
    )
    commitment: NonNegativeReal = Field(
        default=0.0,
        description="Acoustic TDMA with outer.collision.form robust, schemes a and b: every "
        "vehicle keeps its plan within this box (per axis) of its last broadcast [m] "
        "(docs/safety.md 'Broadcast commitment'); 0: none.",
    )
    commitment_growth: NonNegativeReal = Field(
        default=0.1,
        description="How much wider the commitment's box is per lead after the second [m].",
    )
    commitment_reserve: NonNegativeReal = Field(
        default=0.0,
        description="Every vehicle's QP keeps the commitment's box this much narrower [m], "
        "so that its previous plan replayed from the measured pose still keeps it "
        "(docs/safety.md 'Broadcast commitment'); below commitment.",
    )

    @model_validator(mode="after")
    def _check(self) -> CommConfig:
        a = self.acoustic
        if a.loss_range is not None and a.loss_range[0] > a.loss_range[1]:
            raise InvalidField(
                "acoustic.loss_range",
                f"{list(a.loss_range)}; allowed: [start, end] with start <= end",
            )
        packet = (a.header_bits + 8 * a.max_payload) / a.bit_rate
        if a.slot is not None and a.slot < packet:
            raise InvalidField(
                "acoustic.slot",
                f"{a.slot:g} s; allowed: at least the packet time {packet:.4g} s",
            )
        return self

    def check(self, scenario: Any) -> None:
        """Checks against the rest of the scenario (its fleet size and link faults).

        Raises
        ------
        InvalidField
            For a slot order that is not a permutation of the nodes, a packet too small for
            a frame, a broadcast commitment without TDMA slots or under scheme (c), or link faults
            (``faults.comm``) next to a link (they model the ideal exchange's losses; the
            acoustic channel has its own).
        """
        a = self.acoustic
        if self.commitment > 0 and (self.channel != "acoustic" or a.mac != "tdma"):
            # receivers bound what a sender broadcast since the plan they hold by its slots
            link = "the ideal channel" if self.channel != "acoustic" else f"mac {a.mac!r}"
            raise InvalidField(
                "comm.commitment",
                f"{self.commitment:g} with {link}; allowed: > 0 only on an acoustic TDMA "
                "channel (receivers count the broadcasts they may have missed from its slot "
                "schedule, docs/safety.md 'Broadcast commitment'), else 0",
            )
        if self.is_default:
            return
        n_nodes = scenario.n_auv + (1 if a.surface_node else 0)
        if a.order is not None and sorted(a.order) != list(range(1, n_nodes + 1)):
            raise InvalidField(
                "comm.acoustic.order",
                f"{list(a.order)}; allowed: a permutation of 1..{n_nodes} (the AUVs"
                + (", then the surface node)" if a.surface_node else ")"),
            )
        frame = CodecSettings().frame_bytes
        if self.channel == "acoustic" and a.max_payload < frame:
            raise InvalidField(
                "comm.acoustic.max_payload",
                f"{a.max_payload} bytes; allowed: >= {frame} (one plan frame per packet)",
            )
        col = scenario.outer.collision
        if self.commitment > 0 and (col.form != "robust" or col.commitment > 0):
            raise InvalidField(
                "comm.commitment",
                f"{self.commitment:g} with outer.collision form {col.form!r} and commitment "
                f"{col.commitment:g}; allowed: form robust and outer.collision.commitment 0 "
                "(the broadcast commitment replaces it, docs/safety.md)",
            )
        if self.commitment > 0 and not Scheme(scenario.scheme).dual_loop:
            raise InvalidField(
                "comm.commitment",
                f"{self.commitment:g} with scheme {scenario.scheme!r}; allowed: 0 (the single "
                "loop plans forces and keeps no broadcast box: its neighbours' radii are the "
                "reachable ones, docs/safety.md 'Scheme (c)'), or scheme a or b",
            )
        if self.commitment_reserve > 0 and not self.commitment_reserve < self.commitment:
            raise InvalidField(
                "comm.commitment_reserve",
                f"{self.commitment_reserve:g} with comm.commitment {self.commitment:g}; "
                "allowed: below the commitment (the QP keeps the box narrowed by it)",
            )
        f = scenario.faults.comm
        if self.trigger.threshold > 0 and f.stale_extrapolation == "mission":
            raise InvalidField(
                "faults.comm.stale_extrapolation",
                f"'mission' with comm.trigger.threshold {self.trigger.threshold:g}; allowed: "
                "hold or linear with an event trigger (it compares the receivers' copy as "
                "they continue it), or threshold 0",
            )
        if f.loss_probability > 0 or f.delay_periods > 0 or f.link_down:
            raise InvalidField(
                "faults.comm",
                "link faults together with a comm section; allowed: the comm section's own "
                "losses (comm.acoustic.loss_probability, burst_*, loss_range)",
            )

    @property
    def is_default(self) -> bool:
        """Today's exchange (no CommExchange is built)."""
        return self.channel == "ideal" and not self.encode and self.trigger.threshold == 0

    @property
    def bit_rate(self) -> float:
        """bit/s of the channel; 0 for the ideal one (the ``channel_bit_rate`` attribute)."""
        return self.acoustic.bit_rate if self.channel == "acoustic" else 0.0

    def settings(self, seed: int, extrapolation: str = "linear") -> CommSettings:
        """The run's settings; ``extrapolation`` is the receivers' rule for stale plans.

        The slot order was checked by :meth:`check`.
        """
        a = self.acoustic
        order = None if a.order is None else tuple(o - 1 for o in a.order)
        start, end = a.loss_range if a.loss_range is not None else (math.inf, math.inf)
        stream = int(np.random.SeedSequence([seed, _COMM_STREAM]).generate_state(1)[0])
        acoustic = AcousticSettings(
            bit_rate=a.bit_rate,
            header_bits=a.header_bits,
            guard_time=a.guard_time,
            max_payload=a.max_payload,
            sound_speed=a.sound_speed,
            max_range=a.max_range,
            mac=Mac(a.mac),
            slot=a.slot,
            order=order,
            loss_probability=a.loss_probability,
            burst_enter=a.burst_enter,
            burst_leave=a.burst_leave,
            loss_range_start=start,
            loss_range_end=end,
            bit_error_rate=a.bit_error_rate,
            seed=stream,
        )
        return CommSettings(
            kind=ChannelKind(self.channel),
            acoustic=acoustic,
            trigger=TriggerSettings(
                threshold=self.trigger.threshold,
                max_silence=self.trigger.max_silence,
                extrapolation="hold" if extrapolation == "hold" else "linear",
            ),
            encode=self.encode,
            surface_node=a.surface_node,
            surface_position=a.surface_position,
            commitment=self.commitment,
            commitment_growth=self.commitment_growth,
            commitment_reserve=self.commitment_reserve,
        )


__all__ = ["AcousticConfig", "CommConfig", "TriggerConfig"]
