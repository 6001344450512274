"""An underwater acoustic broadcast channel: packet times, MAC, propagation, loss.

The channel moves opaque frames (bytes, :mod:`auvdmpc.comm.codec`) between ``n_nodes``
nodes (the AUVs, and optionally a surface node) in continuous time
(docs/communication.md "Channel"):

* a packet of ``b`` payload bytes occupies the sender's transducer for
  ``(header_bits + 8 b) / bit_rate`` seconds;
* the MAC is TDMA (every node owns a slot of a fixed cycle, in ``order``; the slot is the
  longest packet plus ``guard_time`` plus the propagation time over ``max_range``, unless
  given) or ALOHA (every node transmits at the events of its own Poisson process of mean
  interval one TDMA cycle; overlapping receptions collide);
* a packet sent at ``t`` over range ``d`` arrives during ``[t + d / c, t + T + d / c]``
  (``c = sound_speed``, the range between the true positions when it is sent);
* a node does not hear while it talks (half-duplex): a reception overlapping one of its
  own transmissions is lost; so are two overlapping receptions (a collision);
* every directed link loses packets independently (``loss_probability``), in bursts
  (Gilbert-Elliott: a link enters its bad state, where everything is lost, with
  ``burst_enter`` and leaves it with ``burst_leave`` per packet), and with a probability
  rising linearly from 0 at ``loss_range_start`` to 1 at ``loss_range_end``; a packet
  that arrives may have bits flipped (``bit_error_rate``; the codec's checksum drops it).

Everything random comes from one generator seeded with ``seed``, drawn in a fixed order,
so a run is reproducible. The caller drives it in windows: :meth:`AcousticChannel.slots`
names the transmission opportunities in ``[t0, t1)``, :meth:`AcousticChannel.send` puts a
frame on the wire at one of them, and :meth:`AcousticChannel.receptions` returns the
receptions completed by ``t1`` once every opportunity before ``t1`` has been used or passed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class ChannelKind(StrEnum):
    """``ideal``: every plan arrives at once, whole (the paper); ``acoustic``: this model."""

    IDEAL = "ideal"
    ACOUSTIC = "acoustic"


class Mac(StrEnum):
    """Medium access: fixed time slots, or random access with collisions."""

    TDMA = "tdma"
    ALOHA = "aloha"


class Outcome(StrEnum):
    """What happened to one packet at one receiver."""

    RECEIVED = "received"
    LOST = "lost"
    """Dropped by the link (independent, burst or range loss)."""
    COLLISION = "collision"
    """Overlapped another reception at the receiver."""
    HALF_DUPLEX = "half_duplex"
    """The receiver was transmitting."""


@dataclass(frozen=True)
class AcousticSettings:
    """Parameters of :class:`AcousticChannel` (defaults: a 500 bit/s PSK-like modem)."""

    bit_rate: float = 500.0
    """bit/s on the wire."""
    header_bits: int = 64
    """Per-packet overhead (preamble, modem header), bits."""
    guard_time: float = 0.1
    """s of silence after every packet in its slot (beyond the propagation guard)."""
    max_payload: int = 32
    """bytes of frame one packet carries."""
    sound_speed: float = 1500.0
    """m/s."""
    max_range: float = 150.0
    """m: the propagation guard of a TDMA slot is max_range / sound_speed."""
    mac: Mac = Mac.TDMA
    slot: float | None = None
    """s; None: the longest packet + guard_time + max_range / sound_speed."""
    order: tuple[int, ...] | None = None
    """TDMA slot order of the nodes; None: 0, 1, ..., n_nodes - 1."""
    loss_probability: float = 0.0
    burst_enter: float = 0.0
    burst_leave: float = 1.0
    loss_range_start: float = math.inf
    loss_range_end: float = math.inf
    bit_error_rate: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        _positive("bit_rate", self.bit_rate)
        _positive("sound_speed", self.sound_speed)
        if self.header_bits < 0:
            raise ValueError(f"header_bits: expected an integer >= 0, got {self.header_bits}")
        if self.max_payload < 1:
            raise ValueError(f"max_payload: expected an integer >= 1, got {self.max_payload}")
        for name in ("guard_time", "max_range"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: expected a finite value >= 0, got {value!r}")
        if self.slot is not None and not self.slot >= self.packet_time(self.max_payload):
            raise ValueError(
                f"slot: expected at least the packet time {self.packet_time(self.max_payload):.4g}"
                f" s, got {self.slot!r}"
            )
        for name in ("loss_probability", "burst_enter", "burst_leave", "bit_error_rate"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name}: expected a value in [0, 1], got {value!r}")
        if not 0 <= self.loss_range_start <= self.loss_range_end:
            raise ValueError(
                "loss_range_start, loss_range_end: expected 0 <= start <= end, got "
                f"{self.loss_range_start!r}, {self.loss_range_end!r}"
            )

    def packet_time(self, payload_bytes: int) -> float:
        """s a packet with ``payload_bytes`` of frame occupies the transducer."""
        return (self.header_bits + 8 * payload_bytes) / self.bit_rate

    @property
    def slot_length(self) -> float:
        """TDMA slot (given, or the longest packet, the guard and the propagation guard)."""
        if self.slot is not None:
            return self.slot
        return (
            self.packet_time(self.max_payload) + self.guard_time + self.max_range / self.sound_speed
        )


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name}: expected a finite value > 0, got {value!r}")


class Transmission(NamedTuple):
    """A packet on the wire."""

    node: int
    start: float
    end: float
    bits: int


class Reception(NamedTuple):
    """One packet at one receiver; ``frame`` is what arrived (bits may be flipped)."""

    receiver: int
    sender: int
    frame: bytes
    start: float
    end: float
    outcome: Outcome


class AcousticChannel:
    """The channel of ``n_nodes`` nodes (see the module text)."""

    def __init__(self, n_nodes: int, settings: AcousticSettings) -> None:
        if n_nodes < 1:
            raise ValueError(f"n_nodes: expected an integer >= 1, got {n_nodes}")
        order = tuple(range(n_nodes)) if settings.order is None else tuple(settings.order)
        if sorted(order) != list(range(n_nodes)):
            raise ValueError(f"order: expected a permutation of 0..{n_nodes - 1}, got {order!r}")
        self.n_nodes = n_nodes
        self.settings = settings
        self.slot_length = settings.slot_length
        self.cycle = self.slot_length * n_nodes
        self._order = order
        self._rng = np.random.default_rng(settings.seed)
        self._bad = np.zeros((n_nodes, n_nodes), dtype=np.bool_)
        self._next_aloha = self._rng.exponential(self.cycle, n_nodes)
        self._sent: list[Transmission] = []
        self._pending: list[Reception] = []
        self._first_end = math.inf
        self.transmissions = 0
        self.bits_sent = 0
        self.airtime = 0.0
        """s of transmission summed over nodes (utilisation = airtime / elapsed time)."""

    # -- medium access ---------------------------------------------------------------------
    def slots(self, t0: float, t1: float) -> list[tuple[float, int]]:
        """Transmission opportunities (time, node) in ``[t0, t1)``, in time order."""
        if self.settings.mac == Mac.TDMA:
            out: list[tuple[float, int]] = []
            # slot s of the schedule starts at s * slot_length (cycle s // n, position s % n)
            s = math.ceil(t0 / self.slot_length - 1e-9)
            while (t := s * self.slot_length) < t1:
                if t >= t0:
                    out.append((t, self._order[s % self.n_nodes]))
                s += 1
            return out
        events: list[tuple[float, int]] = []
        for node in range(self.n_nodes):
            while self._next_aloha[node] < t1:
                if self._next_aloha[node] >= t0:
                    events.append((float(self._next_aloha[node]), node))
                # a node never starts before its longest packet ended; mean interval: cycle
                gap = self.settings.packet_time(self.settings.max_payload)
                self._next_aloha[node] += gap + self._rng.exponential(max(self.cycle - gap, 0.0))
        events.sort()
        return events

    def slot_stamps(self, node: int, first: int, last: int, period: float) -> list[int] | None:
        """The stamps ``first..last`` of the plans ``node`` may send (TDMA: a slot of its
        within period stamp + 1, where the newest plan is the previous period's); None for
        ALOHA (any period may hold one). Every node knows the schedule."""
        if self.settings.mac != Mac.TDMA:
            return None
        L, n = self.slot_length, self.n_nodes
        pos = self._order.index(node)
        # slot s (at t = s L) lies in the window of period floor(t / T_s), as in :meth:`slots`
        s = math.ceil((first + 1) * period / L - 1e-9)
        s += (pos - s) % n
        out: list[int] = []
        while (t := s * L) < (last + 2) * period:
            stamp = math.floor(t / period) - 1  # t in [p T_s, (p + 1) T_s): window p
            if first <= stamp <= last:
                out.append(stamp)
            s += n
        return out

    # -- physics ---------------------------------------------------------------------------
    def _link_lost(self, receiver: int, sender: int, distance: float) -> bool:
        """One packet's loss draw on link (receiver, sender): burst state, iid, range."""
        s = self.settings
        bad = self._bad[receiver, sender]
        if s.burst_enter > 0 or bad:
            u = self._rng.random()
            bad = (u >= s.burst_leave) if bad else (u < s.burst_enter)
            self._bad[receiver, sender] = bad
        lost = bool(bad)
        if s.loss_probability > 0 and self._rng.random() < s.loss_probability:
            lost = True
        if distance > s.loss_range_start:
            span = s.loss_range_end - s.loss_range_start
            p = 1.0 if span <= 0 else min(1.0, (distance - s.loss_range_start) / span)
            if self._rng.random() < p:
                lost = True
        return lost

    def _flip_bits(self, frame: bytes) -> bytes:
        ber = self.settings.bit_error_rate
        if ber <= 0:
            return frame
        flips = self._rng.random(8 * len(frame)) < ber
        if not flips.any():
            return frame
        mask = np.packbits(flips).tobytes()
        return bytes(a ^ b for a, b in zip(frame, mask, strict=True))

    def send(self, node: int, start: float, frame: bytes, positions: FloatArray) -> Transmission:
        """Put ``frame`` on the wire from ``node`` at ``start``; ``positions`` (n_nodes, 3)
        are the true positions then (the range of every link).

        Raises
        ------
        ValueError
            For a frame longer than ``max_payload`` or an unknown node.
        """
        s = self.settings
        if not 0 <= node < self.n_nodes:
            raise ValueError(f"node: expected 0..{self.n_nodes - 1}, got {node}")
        if len(frame) > s.max_payload:
            raise ValueError(f"frame: expected at most {s.max_payload} bytes, got {len(frame)}")
        bits = s.header_bits + 8 * len(frame)
        duration = bits / s.bit_rate
        tx = Transmission(node, start, start + duration, bits)
        self._sent.append(tx)
        self.transmissions += 1
        self.bits_sent += bits
        self.airtime += duration
        delays = np.linalg.norm(positions - positions[node], axis=1) / s.sound_speed
        lossy = (
            s.burst_enter > 0
            or s.loss_probability > 0
            or math.isfinite(s.loss_range_start)
            or self._bad[:, node].any()
        )
        for receiver in range(self.n_nodes):
            if receiver == node:
                continue
            d = float(delays[receiver])
            lost = lossy and self._link_lost(receiver, node, d * s.sound_speed)
            data = frame if lost else self._flip_bits(frame)
            outcome = Outcome.LOST if lost else Outcome.RECEIVED
            end = start + d + duration
            self._pending.append(Reception(receiver, node, data, start + d, end, outcome))
            self._first_end = min(self._first_end, end)
        return tx

    def receptions(self, t1: float) -> list[Reception]:
        """Receptions completed by ``t1`` (in order of completion), with their outcome.

        Call only once every opportunity before ``t1`` has been sent or passed: a
        reception is judged against every transmission that started before it ended.
        """
        if not self._pending or self._first_end > t1:
            return []
        done = [r for r in self._pending if r.end <= t1]
        self._pending = [r for r in self._pending if r.end > t1]
        self._first_end = min((r.end for r in self._pending), default=math.inf)
        at: dict[int, list[Reception]] = {}  # every packet reaching a receiver, by receiver
        for other in (*done, *self._pending):
            at.setdefault(other.receiver, []).append(other)
        talks: dict[int, list[Transmission]] = {}
        for tx in self._sent:
            talks.setdefault(tx.node, []).append(tx)
        out: list[Reception] = []
        for r in sorted(done, key=lambda x: (x.end, x.receiver, x.sender)):
            outcome = r.outcome
            if outcome == Outcome.RECEIVED:
                if any(tx.start < r.end and r.start < tx.end for tx in talks.get(r.receiver, ())):
                    outcome = Outcome.HALF_DUPLEX
                elif any(
                    o.sender != r.sender and o.start < r.end and r.start < o.end
                    for o in at[r.receiver]
                ):  # another packet (lost or not, it carries energy) overlaps it
                    outcome = Outcome.COLLISION
            out.append(r._replace(outcome=outcome))
        horizon = t1 - 2.0 * self.cycle - self.settings.max_range / self.settings.sound_speed
        self._sent = [tx for tx in self._sent if tx.end > horizon]
        return out

    def wire_bits(self, t0: float, t1: float) -> FloatArray:
        """Bits each node put on the wire during ``[t0, t1)`` (a packet is split by time)."""
        out = np.zeros(self.n_nodes)
        rate = self.settings.bit_rate
        # newest first (they are in start order, none longer than the longest packet): stop
        # at the first that started a longest packet before t0
        longest = self.settings.packet_time(self.settings.max_payload)
        for tx in reversed(self._sent):
            if tx.start < t0 - longest:
                break
            overlap = min(tx.end, t1) - max(tx.start, t0)
            if overlap > 0:
                out[tx.node] += overlap * rate
        return out


__all__ = [
    "AcousticChannel",
    "AcousticSettings",
    "ChannelKind",
    "Mac",
    "Outcome",
    "Reception",
    "Transmission",
]
