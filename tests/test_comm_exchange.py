"""The exchange behind a link: receivers hold decoded plans with their true stamps, at the
period after their reception ended; counters per period (docs/communication.md)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from auvdmpc.comm.channel import AcousticSettings, ChannelKind
from auvdmpc.comm.exchange import RAW_WORD_BYTES, CommExchange, CommSettings
from auvdmpc.comm.trigger import TriggerSettings
from auvdmpc.network import LEADER, Message

NP = 20
TS = 0.5
N = 3
ADJ = np.ones((N, N)) - np.eye(N)


def plan(i: int, k: int) -> np.ndarray:
    t = TS * (k + np.arange(1, NP + 1))
    y = np.zeros((NP, 5))
    y[:, 0] = 10.0 * i + 1.0 * t
    y[:, 1] = 5.0 * i
    y[:, 2] = -5.0
    return y


def drive(ex: CommExchange, periods: int) -> list:
    ex.post([Message(i, -1, plan(i, -1)) for i in range(N)])
    rows = []
    for k in range(periods):
        ex.observe(np.array([plan(i, k)[0, :3] for i in range(N)]))
        ex.post([Message(i, k, plan(i, k)) for i in range(N)])
        rows.append(ex.counters(k))
    return rows


def test_acoustic_tdma_timeline_and_ages() -> None:
    # 64 + 256 bits at 640 bit/s: 0.5 s packets; slot 0.5 + 0.1 + 0.1 = 0.7 s; cycle 2.1 s
    acoustic = AcousticSettings(bit_rate=640.0, header_bits=64, guard_time=0.1, max_range=150.0)
    ex = CommExchange(N, ADJ, CommSettings(kind=ChannelKind.ACOUSTIC, acoustic=acoustic), TS, NP)
    assert ex.channel is not None and ex.channel.slot_length == pytest.approx(0.7)
    ex.post([Message(i, -1, plan(i, -1)) for i in range(N)])
    assert ex.received(1, 0) is not None and ex.received(1, 0).stamp == -1
    # period 0's plans are posted at t = 0.5: node 0's slot at 2.1 s (period 4) carries
    # plan 3; the packet ends at 2.6 s + 10 m / 1500 m/s, readable from period 6 (held once
    # period 5 has been posted)
    for k in range(6):
        ex.observe(np.array([plan(i, k)[0, :3] for i in range(N)]))
        ex.post([Message(i, k, plan(i, k)) for i in range(N)])
        if k < 4:
            assert ex.received(1, 0).stamp == -1
    held = ex.received(1, 0)
    assert held is not None and held.stamp == 3
    assert np.linalg.norm(held.y_plan[:, :3] - plan(0, 3)[:, :3], axis=1).max() <= (
        ex.position_bound(1, 0)
    )
    assert ex.position_bound(1, 0) < 0.05
    # the message carries the same bound to the robust rows (docs/safety.md)
    assert held.position_bound == ex.position_bound(1, 0) > 0.0


def test_acoustic_counters_never_exceed_the_bit_rate() -> None:
    acoustic = AcousticSettings(bit_rate=500.0)
    ex = CommExchange(N, ADJ, CommSettings(kind=ChannelKind.ACOUSTIC, acoustic=acoustic), TS, NP)
    rows = drive(ex, 400)
    fleet_bits = np.array([8 * r.bytes_sent.sum() for r in rows])
    assert fleet_bits.max() <= 500.0 * TS + 1e-6
    sent = sum(int(r.messages_sent.sum()) for r in rows)
    got = sum(int(r.messages_received.sum()) for r in rows)
    assert sent > 0 and got == pytest.approx(2 * sent, abs=2 * N)  # every neighbour hears it
    # 96-bit-per-packet frames: total bits on the wire = packets x (header + 8 x 32)
    assert fleet_bits.sum() == pytest.approx(sent * (64 + 256), abs=64 + 256)


def test_ideal_periodic_raw_counts_and_event_trigger_silence() -> None:
    ex = CommExchange(N, ADJ, CommSettings(trigger=TriggerSettings(threshold=0.0)), TS, NP)
    rows = drive(ex, 5)
    assert all((r.bytes_sent == RAW_WORD_BYTES * (2 + NP * 5)).all() for r in rows)
    assert all((r.messages_received == N - 1).all() for r in rows)
    held = ex.received(2, 1)
    assert held is not None and held.stamp == 4 and np.array_equal(held.y_plan, plan(1, 4))
    # a straight line is continued exactly by the receivers: silent but for heartbeats
    trig = TriggerSettings(threshold=0.7, max_silence=10)
    ex = CommExchange(N, ADJ, CommSettings(trigger=trig), TS, NP)
    rows = drive(ex, 40)
    sent = np.array([r.messages_sent for r in rows])
    assert sent.sum(axis=0).tolist() == [4, 4, 4]  # periods 0, 10, 20, 30
    assert ex.received(0, 1).stamp == 30
    assert ex.position_bound(0, 1) == pytest.approx(0.7)
    assert ex.received(0, 1).position_bound == pytest.approx(0.7)
    # a sender's own declared bound (its navigation's) adds to the link's
    ex = CommExchange(N, ADJ, CommSettings(trigger=TriggerSettings(threshold=0.0)), TS, NP)
    ex.post([Message(i, 0, plan(i, 0), position_bound=0.25 * i) for i in range(N)])
    assert ex.received(0, 2).position_bound == ex.position_bound(0, 2) == pytest.approx(0.5)


def test_surface_node_broadcasts_the_leader_and_the_mission_is_the_default() -> None:
    acoustic = AcousticSettings(bit_rate=2000.0)
    over = CommSettings(kind=ChannelKind.ACOUSTIC, acoustic=acoustic)
    mission = CommExchange(N, ADJ, over, TS, NP)
    mission.post_leader(Message(LEADER, 0, plan(0, 0)))
    assert mission.received(1, LEADER) is not None  # held at once, no message
    settings = dataclasses.replace(
        CommSettings(kind=ChannelKind.ACOUSTIC, acoustic=acoustic), surface_node=True
    )
    ex = CommExchange(N, ADJ, settings, TS, NP)
    assert ex.channel is not None and ex.channel.n_nodes == N + 1
    ex.post([Message(i, -1, plan(i, -1)) for i in range(N)])
    assert ex.received(1, LEADER) is None
    for k in range(12):
        ex.post_leader(Message(LEADER, k, plan(0, k)))
        ex.observe(np.array([plan(i, k)[0, :3] for i in range(N)]))
        ex.post([Message(i, k, plan(i, k)) for i in range(N)])
    held = ex.received(1, LEADER)
    assert held is not None and held.sender == LEADER and 0 <= held.stamp <= 11


def test_a_frame_longer_than_a_packet_is_rejected() -> None:
    small = AcousticSettings(max_payload=16)
    with pytest.raises(ValueError, match="max_payload"):
        CommExchange(N, ADJ, CommSettings(kind=ChannelKind.ACOUSTIC, acoustic=small), TS, NP)


def test_proximity_compares_the_shifted_copies_at_common_samples() -> None:
    """Two vehicles 8 m apart, one closing at 1 m/s on the other: a candidate within 6 m
    only once the copy, shifted by its age, comes that close at a common sample."""
    n = 2
    ex = CommExchange(n, np.ones((n, n)) - np.eye(n), CommSettings(), TS, NP)
    t = TS * np.arange(1, NP + 1)

    def plans(k: int, speed: float) -> list[Message]:
        still = np.zeros((NP, 5))
        still[:, 0] = 8.0
        moving = np.zeros((NP, 5))
        moving[:, 0] = speed * (t + TS * k)
        return [Message(0, k, moving), Message(1, k, still)]

    ex.post(plans(0, 0.0))
    assert [c.tolist() for c in ex.proximity_candidates(6.0)] == [[], []]
    ex.post(plans(1, 0.25))  # 0 reaches 8 - 6 = 2 m at t = 8 s, within the horizon
    assert [c.tolist() for c in ex.proximity_candidates(6.0)] == [[1], [0]]
    # sent once, then silent (receivers continue the copy exactly): the copy, extrapolated
    # by its age, and the trigger's threshold (the copy's bound, 1 m) decide
    trig = TriggerSettings(threshold=1.0, max_silence=1000)
    ex = CommExchange(n, np.ones((n, n)) - np.eye(n), CommSettings(trigger=trig), TS, NP)
    ex.post(plans(0, 0.05))  # 0.5 m at the end of the horizon: 7.5 m > 6 + 1
    assert ex.proximity_candidates(6.0)[1].tolist() == []
    for k in range(1, 25):
        ex.post(plans(k, 0.05))
    assert ex.received(1, 0).stamp == 0  # never sent again
    # age 25: the copy's last sample is continued to 0.5 + 25 x 0.025 = 1.125 m: 6.875 m
    assert ex.proximity_candidates(6.0)[1].tolist() == [0]


def test_proximity_is_widened_by_the_age_of_each_held_copy() -> None:
    """With a ``widening`` (the robust rows', docs/safety.md "Who enters the QP") and the
    period, a copy is searched within radius + bound + widening(age, bound)."""
    n = 2
    widening = lambda age, bound: 1.0 * age  # noqa: E731
    adj = np.ones((n, n)) - np.eye(n)
    ex = CommExchange(n, adj, CommSettings(), TS, NP, widening)
    still = np.zeros((NP, 5))
    far = still.copy()
    far[:, 0] = 8.0  # 8 m apart, both at rest
    ex.post([Message(0, 0, still), Message(1, 0, far)])
    assert [c.tolist() for c in ex.proximity_candidates(6.0)] == [[], []]
    assert [c.tolist() for c in ex.proximity_candidates(6.0, 1)] == [[], []]  # 6 + 1 < 8
    assert [c.tolist() for c in ex.proximity_candidates(6.0, 3)] == [[1], [0]]  # 6 + 3 > 8
