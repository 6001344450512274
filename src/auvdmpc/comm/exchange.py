"""The fleet's plan exchange over a real link: codec, trigger and channel together.

:class:`CommExchange` is a :class:`auvdmpc.network.PlanExchange` whose messages cross a
link (docs/communication.md):

* on the **ideal** channel a vehicle's plan, if its trigger fires, arrives at once at
  every other vehicle (readable next period, as in the paper), as float64 (816 bytes with
  its sender and stamp) or, with ``encode``, as a codec frame;
* on the **acoustic** channel (:class:`auvdmpc.comm.channel.AcousticChannel`) the newest
  plan of a vehicle is encoded at its transmission opportunity (if its trigger fires and
  it was not sent already), and every receiver that decodes it holds it from the first
  period after its reception ended; receivers therefore hold different, older plans.

Receivers see only decoded plans, stamped with their true period, so the agent shifts them
by their true age. Every received plan comes with the distance within which it is known
(:meth:`CommExchange.position_bound`: the frame's reconstruction bound plus the trigger's
threshold). The virtual leader's reference is the mission loaded before the dive (every
vehicle holds it, no messages), unless a surface node broadcasts it in its own slot. The
pose "broadcast" before the first solve (stamp -1) is known at launch, like the mission.

Per controller period and vehicle it counts bytes on the wire (headers included, a packet
split by its time on the wire), packets sent, and packets received, lost (link loss,
collision, half-duplex) and corrupt (dropped by the codec) at that vehicle as receiver.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from auvdmpc.comm.channel import AcousticChannel, AcousticSettings, ChannelKind, Mac, Outcome
from auvdmpc.comm.codec import (
    SENDER_LEADER,
    CodecSettings,
    DecodedPlan,
    DecodeError,
    PlanCodec,
    unwrap_stamp,
)
from auvdmpc.comm.trigger import EventTrigger, TriggerSettings
from auvdmpc.mpc.broadcast import BROADCAST_FIRST_LEAD
from auvdmpc.mpc.safety import START_STAMP, uncommitted
from auvdmpc.network import (
    LEADER,
    BroadcastBox,
    Commitment,
    Message,
    MissionTrack,
    PlanExchange,
    continue_along,
)

FloatArray = NDArray[np.float64]

#: Per-period, per-vehicle log arrays of the link (docs/results.md): name, dtype.
COUNTER_ARRAYS: dict[str, type] = {
    "bytes_sent": np.float64,
    "messages_sent": np.int32,
    "messages_received": np.int32,
    "messages_lost": np.int32,
    "messages_corrupt": np.int32,
}

#: Bytes of a raw plan on the ideal channel: sender, stamp and Np x 5 values, 8 bytes each.
RAW_WORD_BYTES = 8


@dataclass(frozen=True)
class CommSettings:
    """Everything :class:`CommExchange` is built from (the scenario's ``comm`` section)."""

    kind: ChannelKind = ChannelKind.IDEAL
    acoustic: AcousticSettings = field(default_factory=AcousticSettings)
    trigger: TriggerSettings = field(default_factory=TriggerSettings)
    codec: CodecSettings = field(default_factory=CodecSettings)
    encode: bool = False
    """Ideal channel: send codec frames instead of float64 plans (acoustic: always)."""
    surface_node: bool = False
    """Acoustic: a surface node at ``surface_position`` broadcasts the leader's reference
    in the last slot; False: the reference is the mission loaded before the dive."""
    surface_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    commitment: float = 0.0
    """Acoustic TDMA: delta_B [m], every vehicle keeps its plan within this box (per axis)
    of its last broadcast, shifted by the receivers' rule; 0: no broadcast commitment
    (docs/safety.md "Broadcast commitment")."""
    commitment_growth: float = 0.1
    """m: the box is this much wider per lead after the first two (a funnel)."""
    commitment_reserve: float = 0.0
    """m: every vehicle's QP keeps the box this much narrower, so its previous plan replayed
    from a pose re-anchored by up to this keeps the box itself (docs/safety.md)."""

    def __post_init__(self) -> None:
        for name in ("commitment", "commitment_growth", "commitment_reserve"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: expected a finite value >= 0 (m), got {value!r}")

    @property
    def default(self) -> bool:
        """Today's exchange: ideal channel, raw plans, every period."""
        return self.kind == ChannelKind.IDEAL and not self.encode and self.trigger.periodic


class PeriodCounters(NamedTuple):
    """Per vehicle, one controller period (docs/results.md)."""

    bytes_sent: FloatArray
    messages_sent: NDArray[np.int32]
    messages_received: NDArray[np.int32]
    messages_lost: NDArray[np.int32]
    messages_corrupt: NDArray[np.int32]


def _zero_counters(n: int) -> PeriodCounters:
    ints = [np.zeros(n, dtype=np.int32) for _ in range(4)]
    return PeriodCounters(np.zeros(n), *ints)


class CommExchange(PlanExchange):
    """Mailboxes of the fleet behind a link (see the module text).

    Parameters
    ----------
    n_auv, adjacency
        As :class:`PlanExchange`.
    settings
        The link.
    period
        Controller period T_s (s): period k spans ``[k T_s, (k + 1) T_s)``.
    horizon
        Length Np of the plans.
    widening
        As :class:`~auvdmpc.network.PlanExchange`'s: the proximity search around each held
        plan is widened by ``widening(age, position_bound)`` (docs/safety.md).
    mission
        The receivers continue stale plans along this mission (the agents'
        ``"mission"`` extrapolation); None: by the trigger's rule (hold or linear).
    """

    def __init__(
        self,
        n_auv: int,
        adjacency: FloatArray,
        settings: CommSettings,
        period: float,
        horizon: int,
        widening: Callable[[int, float], float] | None = None,
        mission: MissionTrack | None = None,
    ) -> None:
        super().__init__(n_auv, adjacency, widening=widening)
        self._mission = mission
        self.settings = settings
        self.period = period
        self.acoustic = settings.kind == ChannelKind.ACOUSTIC
        encoded = self.acoustic or settings.encode
        self.codec = PlanCodec(horizon, settings.codec) if encoded else None
        self._triggers = [EventTrigger(settings.trigger) for _ in range(n_auv)]
        self._threshold = settings.trigger.threshold
        n_nodes = n_auv + (1 if self.acoustic and settings.surface_node else 0)
        self.channel = AcousticChannel(n_nodes, settings.acoustic) if self.acoustic else None
        if self.codec is not None and self.acoustic:
            if self.codec.frame_bytes > settings.acoustic.max_payload:
                raise ValueError(
                    f"acoustic.max_payload: expected at least the codec's frame of "
                    f"{self.codec.frame_bytes} bytes, got {settings.acoustic.max_payload}"
                )
        self._positions = np.zeros((n_nodes, 3))
        self._positions[n_auv:] = settings.surface_position
        self._newest: list[Message | None] = [None] * n_auv
        self._sent_stamp = np.full(n_auv, -2, dtype=np.int64)
        self._leader_newest: Message | None = None
        self._leader_sent = -2
        # what receiver i holds from sender j (column n_auv: the leader), with its bound
        self._inbox: list[list[Message | None]] = [[None] * (n_auv + 1) for _ in range(n_auv)]
        # the codec frame each held plan was decoded from (None: a raw plan)
        self._frames: list[list[bytes | None]] = [[None] * (n_auv + 1) for _ in range(n_auv)]
        # frames the senders encoded themselves (a fleet's agents): sender -> (stamp, frame)
        self._offered: dict[int, tuple[int, bytes, DecodedPlan]] = {}
        self._bound = np.zeros((n_auv, n_auv + 1))
        # positions of the held plans and of every vehicle's own newest plan (proximity)
        self._held_pos = np.zeros((n_auv, n_auv, horizon, 3))
        self._has = np.zeros((n_auv, n_auv), dtype=np.bool_)
        self._held_stamp = np.zeros((n_auv, n_auv), dtype=np.int64)
        self._own_pos = np.zeros((n_auv, horizon, 3))
        self._has_own = np.zeros(n_auv, dtype=np.bool_)
        self._starts = np.zeros(n_auv + 1, dtype=np.intp)
        self._others = np.zeros(n_auv * n_auv, dtype=np.intp)
        self._linear = settings.trigger.extrapolation == "linear"
        self._now = 0
        # a broadcast commitment needs a schedule every receiver knows (TDMA)
        self._committed_mac = self.channel is not None and settings.acoustic.mac == Mac.TDMA
        self.flat = BROADCAST_FIRST_LEAD + self._in_flight_periods()
        """Leads up to which a broadcast's box is delta_B wide: the receivers' link of a
        broadcast in flight then costs sqrt(3) delta_B, whatever the growth
        (docs/safety.md "Broadcast commitment")."""
        self._links: dict[tuple[int, int, int], tuple[int, ...]] = {}
        self._sent_frames: dict[bytes, DecodedPlan] = {}
        self._counters: dict[int, PeriodCounters] = {}
        self.frames_sent = 0

    def _in_flight_periods(self) -> int:
        """Largest age [periods] of a broadcast its receivers may not hold yet, for ranges up
        to the TDMA guard's ``max_range``: sent at most a period after its stamp's period
        ends, on the wire for one packet time plus the propagation, held from the next
        period (0 without an acoustic channel)."""
        if self.channel is None:
            return 0
        a = self.settings.acoustic
        wire = a.packet_time(a.max_payload) + a.max_range / a.sound_speed
        return 1 + math.ceil(wire / self.period)

    # -- inputs ----------------------------------------------------------------------------
    def observe(self, positions: FloatArray) -> None:
        """The vehicles' true positions (N, >= 3) now (the ranges of the next packets)."""
        self._positions[: self.n_auv] = np.asarray(positions)[:, :3]

    def counters(self, k: int) -> PeriodCounters:
        """Counters of period k (zeros for a period without traffic); forgets them."""
        return self._counters.pop(k, None) or _zero_counters(self.n_auv)

    def record(self, k: int, arrays: dict[str, NDArray[Any]], row: int) -> None:
        """Write period k's counters into row ``row`` of the :data:`COUNTER_ARRAYS` logs
        (a period without traffic leaves the row as it is: the logs are filled with 0)."""
        counters = self._counters.pop(k, None)
        if counters is None:
            return
        for name in COUNTER_ARRAYS:
            arrays[name][row] = getattr(counters, name)

    def _row(self, k: int) -> PeriodCounters:
        if k not in self._counters:
            self._counters[k] = _zero_counters(self.n_auv)
        return self._counters[k]

    # -- sending ---------------------------------------------------------------------------
    def offer_frame(self, stamp: int, frame: bytes, decoded: DecodedPlan) -> None:
        """The codec frame a sender encoded of its plan of period ``stamp`` itself (a fleet
        agent's modem; ``decoded``: :meth:`PlanCodec.decode` of it, sender checked): the
        channel carries these bytes instead of encoding that plan here."""
        self._offered[decoded.sender] = (stamp, frame, decoded)

    def _encoded(self, m: Message) -> tuple[bytes, DecodedPlan]:
        """The frame of a plan (the sender's own, if it offered one) and what it decodes to."""
        assert self.codec is not None
        offered = self._offered.get(m.sender)
        if offered is not None and offered[0] == m.stamp:
            return offered[1], offered[2]
        return self.codec.encode_decoded(m.sender, m.stamp, m.y_plan, m.active)

    def post(self, messages: list[Message]) -> None:
        """This period's plans; on the acoustic channel, also the traffic of the next period."""
        if not messages:
            return
        stamp = max(m.stamp for m in messages)
        for m in messages:
            self._newest[m.sender] = m
            self._own_pos[m.sender] = m.y_plan[:, :3]
            self._has_own[m.sender] = True
        self._now = stamp + 1
        self._links.clear()
        if stamp <= START_STAMP:  # the poses before the first solve: known at launch
            for m in messages:
                self._hold_everywhere(m, 0.0)
            return
        if not self.acoustic:
            self._post_ideal(messages, stamp)
            return
        self._run_window(stamp + 1)

    def post_leader(self, message: Message) -> None:
        """The virtual leader's plan of this period (the mission, or the surface node's)."""
        super().post_leader(message)
        self._leader_newest = message

    def _post_ideal(self, messages: list[Message], stamp: int) -> None:
        row = self._row(stamp)
        n = self.n_auv
        for m in messages:
            if not self._triggers[m.sender].should_send(m.stamp, m.y_plan):
                continue
            frame: bytes | None = None
            if self.codec is None:
                size = RAW_WORD_BYTES * (2 + m.y_plan.size)
                y_sent, bound = m.y_plan, 0.0
            else:
                frame, got = self._encoded(m)
                size, bound = len(frame), got.bound
                y_sent = got.y_plan
            # the receivers' bound (position_bound) rides on the message (docs/safety.md)
            known = m.position_bound + bound + self._threshold
            sent = Message(m.sender, m.stamp, y_sent, m.active, known)
            self._triggers[m.sender].sent(m.stamp, sent.y_plan)
            row.bytes_sent[m.sender] += size
            row.messages_sent[m.sender] += 1
            row.messages_received[:] += 1
            row.messages_received[m.sender] -= 1
            self.frames_sent += 1
            self.messages_delivered += n - 1
            self._hold_everywhere(sent, bound + m.position_bound, frame)

    def _frame_of(self, node: int, k: int) -> tuple[bytes, DecodedPlan] | None:
        """The frame node sends at an opportunity in period k, or None (nothing new)."""
        assert self.codec is not None
        if node >= self.n_auv:  # the surface node
            leader = self._leader_newest
            if leader is None or leader.stamp == self._leader_sent:
                return None
            self._leader_sent = leader.stamp
            frame, got = self.codec.encode_decoded(SENDER_LEADER, leader.stamp, leader.y_plan)
        else:
            m = self._newest[node]
            if m is None or m.stamp < 0 or m.stamp == self._sent_stamp[node]:
                return None
            if not self._triggers[node].should_send(m.stamp, m.y_plan):
                return None
            frame, got = self._encoded(m)
            self._sent_stamp[node] = m.stamp
            self._triggers[node].sent(m.stamp, got.y_plan)
        return frame, got

    def _run_window(self, k: int) -> None:
        """Period k of the acoustic channel: its transmissions and completed receptions."""
        assert self.channel is not None and self.codec is not None
        t0, t1 = k * self.period, (k + 1) * self.period
        for t, node in self.channel.slots(t0, t1):
            out = self._frame_of(node, k)
            if out is not None:
                # what its receivers decode from the frame as sent (decode reproduces
                # encode_decoded's plan exactly, tests/test_comm_codec.py): no decode then
                self._sent_frames[out[0]] = out[1]
                self.channel.send(node, t, out[0], self._positions)
                if node < self.n_auv:
                    self._row(k).messages_sent[node] += 1
                self.frames_sent += 1
        bits = self.channel.wire_bits(t0, t1)[: self.n_auv]
        if bits.any():
            self._row(k).bytes_sent[:] += bits / 8.0
        receptions = self.channel.receptions(t1)
        if len(self._sent_frames) > 4 * self.channel.n_nodes:
            # frames older than a few cycles have been received or lost by now
            keep = list(self._sent_frames.items())[-2 * self.channel.n_nodes :]
            self._sent_frames = dict(keep)
        if not receptions:
            return
        row = self._row(k)
        # one decode and one message per distinct frame, shared by its receivers
        decoded: dict[bytes, tuple[DecodedPlan, Message] | DecodeError] = {}
        for r in receptions:
            if r.receiver >= self.n_auv:  # the surface node listens to nobody
                continue
            if r.outcome != Outcome.RECEIVED:
                row.messages_lost[r.receiver] += 1
                self.messages_lost += 1
                continue
            got = decoded.get(r.frame)
            if got is None:
                got = decoded[r.frame] = self._message(r.frame, k)
            if isinstance(got, DecodeError):
                row.messages_corrupt[r.receiver] += 1
                self.messages_lost += 1
                continue
            row.messages_received[r.receiver] += 1
            self.messages_delivered += 1
            self._hold(r.receiver, *got, r.frame)

    def _message(self, frame: bytes, k: int) -> tuple[DecodedPlan, Message] | DecodeError:
        """A frame decoded in period k, and the message its receivers hold (true stamp)."""
        assert self.codec is not None
        sent = self._sent_frames.get(frame)
        got = sent if sent is not None else self.codec.decode(frame)
        if isinstance(got, DecodeError):
            return got
        if got.sender == SENDER_LEADER:
            return got, Message(LEADER, unwrap_stamp(got.stamp_mod, k), got.y_plan, got.active)
        known = got.bound + self._threshold  # the receivers' bound (docs/safety.md)
        stamp = unwrap_stamp(got.stamp_mod, k)
        return got, Message(got.sender, stamp, got.y_plan, got.active, known)

    # -- receiving -------------------------------------------------------------------------
    def _hold(self, i: int, got: DecodedPlan, msg: Message, frame: bytes) -> None:
        j = self.n_auv if msg.sender == LEADER else msg.sender
        if j == i or j > self.n_auv:
            return
        held = self._inbox[i][j]
        if held is not None and held.stamp >= msg.stamp:
            return  # an older frame overtaken by a newer one
        self._inbox[i][j] = msg
        self._frames[i][j] = frame
        self._bound[i, j] = got.bound + (0.0 if j == self.n_auv else self._threshold)
        if j < self.n_auv:
            self._keep_held(i, j, msg)

    def _hold_everywhere(self, msg: Message, bound: float, frame: bytes | None = None) -> None:
        j = msg.sender
        for i in range(self.n_auv):
            if i != j:
                self._inbox[i][j] = msg
                self._frames[i][j] = frame
                self._bound[i, j] = bound + (self._threshold if msg.stamp >= 0 else 0.0)
                self._keep_held(i, j, msg)

    def _keep_held(self, i: int, j: int, msg: Message) -> None:
        self._held_pos[i, j] = msg.y_plan[:, :3]
        self._has[i, j] = True
        self._held_stamp[i, j] = msg.stamp

    def received(self, i: int, j: int) -> Message | None:
        """The newest decoded plan AUV i holds from j (the leader's: the mission's, or the
        surface node's)."""
        if j == LEADER:
            if self.acoustic and self.settings.surface_node:
                return self._inbox[i][self.n_auv]
            return super().received(i, LEADER)
        return self._inbox[i][j]

    def received_frame(self, i: int, j: int) -> bytes | None:
        """The codec frame AUV i decoded the plan it holds from j from (None: a raw plan,
        the mission's leader plan, or the poses known at launch)."""
        return self._frames[i][self.n_auv if j == LEADER else j]

    def latest(self, j: int) -> Message | None:
        """The newest plan of AUV j any vehicle holds."""
        best: Message | None = None
        for i in range(self.n_auv):
            m = self._inbox[i][j]
            if m is not None and (best is None or m.stamp > best.stamp):
                best = m
        return best

    def position_bound(self, i: int, j: int) -> float:
        """m within which AUV i knows the positions of the plan it holds from j."""
        return float(self._bound[i, self.n_auv if j == LEADER else j])

    def broadcast_reference(self, j: int, k: int) -> BroadcastBox | None:
        """AUV j's last frame as decoded and the box of its plan of period k, on an acoustic
        TDMA link with a broadcast commitment (docs/safety.md "Broadcast commitment"): the
        hold is the number of periods until the plan j sends next (from its slots)."""
        s = self.settings
        if s.commitment <= 0.0 or not self._committed_mac:
            return None
        ref = self._triggers[j].reference
        if ref is None or uncommitted(ref[0]):
            return None  # a first plan is made blind: nobody is committed to it (docs/safety.md)
        assert self.channel is not None
        cycle = math.ceil(self.channel.cycle / self.period) + 1
        stamps = self.channel.slot_stamps(j, k, k + cycle, self.period) or [k]
        return BroadcastBox(
            Message(j, ref[0], ref[1]), s.commitment, s.commitment_growth, stamps[0] - k,
            s.commitment_reserve, self.flat,
        )  # fmt: skip

    def commitment(self, i: int, j: int, k: int) -> Commitment | None:
        """What AUV i knows at period k of j's promise about the plan it holds from j.

        Acoustic TDMA with a broadcast commitment: ``sqrt(3) delta_B`` and one link per
        slot of j whose plan i may not hold (stamps after the held one up to k, the next
        slot's included). Ideal channel with an event trigger (lossless): j's plans since
        the held one were not sent, so each is within the threshold of it (plus the
        frame's bound); the current one may be new (the ``rho(1, .)`` of
        :func:`auvdmpc.mpc.broadcast.broadcast_rho`). Else None.
        """
        held = self._inbox[i][j]
        if held is None or held.stamp < 0 or not held.active:
            return None
        if not self.acoustic:
            if self._threshold <= 0.0:
                return None
            return Commitment(float(self._bound[i, j]), (), 0.0, 0.0, in_box=False)
        delta = self.settings.commitment
        if delta <= 0.0 or not self._committed_mac or uncommitted(held.stamp):
            return None  # nobody is committed to a first plan ("Cold start")
        key = (j, held.stamp, k)
        links = self._links.get(key)
        if links is None:
            assert self.channel is not None
            stamps = self.channel.slot_stamps(j, held.stamp + 1, k, self.period) or []
            links = self._links[key] = tuple(k - s for s in stamps)
        growth = self.settings.commitment_growth
        return Commitment(math.sqrt(3.0) * delta, links, delta, growth, flat=self.flat)

    def proximity_candidates(self, radius: float, k: int | None = None) -> list[NDArray[np.intp]]:
        """For every AUV i, the AUVs j whose plan as i holds it comes within ``radius`` plus
        its bound of i's own plan at a common sample (plus the ``widening`` of its age at
        period ``k``, if both are given: docs/safety.md "Who enters the QP").

        Both plans are shifted to the next period as the agent shifts them (its own by one
        sample, held; the other's by its age, held while at most one period old, then
        continued with the receivers' extrapolation), so this is the comparison of (26)
        on what each receiver holds; one compiled pass over the pairs, O(N^2 Np).
        """
        n = self.n_auv
        bound = self._bound
        if self._widening is not None and k is not None:
            bound = bound.copy()
            seen: dict[tuple[int, float], float] = {}  # few distinct (age, bound) per period
            for i, j in zip(*np.nonzero(self._has), strict=True):
                msg = self._inbox[i][j]
                if msg is not None:
                    key = (k - msg.stamp, msg.position_bound)
                    if key not in seen:
                        seen[key] = self._widening(*key)
                    bound[i, j] += seen[key]
        held, stamps = self._held_pos, self._held_stamp
        if self._mission is not None:  # continued as the agents continue them, then compared
            held = np.empty_like(held)
            _continue_held(
                self._held_pos, self._has, self._held_stamp, self._now, self._mission.grid,
                self._mission.blend, held,
            )  # fmt: skip
            stamps = np.full_like(stamps, self._now)
        _held_close(
            self._own_pos, self._has_own, held, self._has, self._now, stamps, bound, radius,
            self._linear and self._mission is None, self._starts, self._others,
        )  # fmt: skip
        found = self._others[: self._starts[n]].copy()
        return [found[self._starts[i] : self._starts[i + 1]] for i in range(n)]


@njit(cache=True)
def _held_close(
    own: FloatArray, has_own: NDArray[np.bool_], held: FloatArray, has: NDArray[np.bool_],
    now: int, stamps: NDArray[np.int64], bound: FloatArray, radius: float, linear: bool,
    starts: NDArray[np.intp], others: NDArray[np.intp],
) -> None:  # fmt: skip
    """The candidates of every i as CSR rows (``others[starts[i]:starts[i + 1]]``): the j
    whose copy at i, shifted to period ``now`` (age ``now - stamps[i, j]``), and i's own
    plan shifted by one come within radius + bound[i, j] at a common sample."""
    n, horizon, _ = own.shape
    last = horizon - 1
    count = 0
    for i in range(n):
        starts[i] = count
        if not has_own[i]:
            continue
        for j in range(n):
            if i == j or not has[i, j]:
                continue
            a = max(now - stamps[i, j], 0)
            r2 = (radius + bound[i, j]) ** 2
            for m in range(horizon):
                o = min(m + 1, last)
                src = m + a
                past = src - last if src > last else 0
                s = min(src, last)
                d2 = 0.0
                for c in range(3):
                    p = held[i, j, s, c]
                    if past > 0 and linear and a > 1 and horizon > 1:
                        p += past * (held[i, j, last, c] - held[i, j, last - 1, c])
                    d = own[i, o, c] - p
                    d2 += d * d
                if d2 < r2:
                    others[count] = j
                    count += 1
                    break
    starts[n] = count


@njit(cache=True)
def _continue_held(
    held: FloatArray, has: NDArray[np.bool_], stamps: NDArray[np.int64], now: int,
    grid: FloatArray, blend: float, out: FloatArray,
) -> None:  # fmt: skip
    """Every held plan shifted to period ``now`` into ``out``: held while at most one period
    old, then continued along the mission (:func:`auvdmpc.network.shift_plan_along`)."""
    n, _, horizon, _ = held.shape
    last = horizon - 1
    for i in range(n):
        for j in range(n):
            if not has[i, j]:
                continue
            age = max(now - stamps[i, j], 0)
            if age > 1:
                continue_along(out[i, j], held[i, j], stamps[i, j], age, grid, blend)
                continue
            for m in range(horizon):
                for c in range(3):
                    out[i, j, m, c] = held[i, j, min(m + age, last), c]


__all__ = [
    "COUNTER_ARRAYS",
    "RAW_WORD_BYTES",
    "CommExchange",
    "CommSettings",
    "PeriodCounters",
]
