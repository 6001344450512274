"""The acoustic channel against hand-computed timelines (docs/communication.md "Channel")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvdmpc.comm.channel import AcousticChannel, AcousticSettings, Mac, Outcome
from auvdmpc.comm.codec import DecodeError, PlanCodec

# 40 header bits + 10 bytes at 100 bit/s: 1.2 s packets; slot 1.2 + 0.1 guard + 150/1500
SETTINGS = AcousticSettings(
    bit_rate=100.0, header_bits=40, guard_time=0.1, max_payload=10, max_range=150.0
)
FRAME = bytes(range(10))
LINE = np.array([[0.0, 0, 0], [150.0, 0, 0], [300.0, 0, 0]])


def test_slot_length_and_tdma_order() -> None:
    assert SETTINGS.packet_time(10) == pytest.approx(1.2)
    assert SETTINGS.slot_length == pytest.approx(1.4)
    ch = AcousticChannel(3, SETTINGS)
    assert ch.cycle == pytest.approx(4.2)
    got = ch.slots(0.0, 5.0)
    assert [n for _, n in got] == [0, 1, 2, 0]
    assert [t for t, _ in got] == pytest.approx([0.0, 1.4, 2.8, 4.2])
    ordered = AcousticChannel(3, AcousticSettings(**{**SETTINGS.__dict__, "order": (2, 0, 1)}))
    got = ordered.slots(4.0, 8.5)
    assert got == [(pytest.approx(4.2), 2), (pytest.approx(5.6), 0), (pytest.approx(7.0), 1),
                   (pytest.approx(8.4), 2)]  # fmt: skip
    given = AcousticChannel(2, AcousticSettings(**{**SETTINGS.__dict__, "slot": 2.0}))
    assert [t for t, _ in given.slots(0.0, 6.0)] == pytest.approx([0.0, 2.0, 4.0])


def test_arrival_is_send_end_plus_range_over_sound_speed() -> None:
    ch = AcousticChannel(3, SETTINGS)
    tx = ch.send(0, 0.0, FRAME, LINE)
    assert (tx.start, tx.end, tx.bits) == (0.0, pytest.approx(1.2), 120)
    assert ch.receptions(1.29) == []
    first = ch.receptions(1.3 + 1e-9)
    assert [(r.receiver, r.outcome) for r in first] == [(1, Outcome.RECEIVED)]
    assert first[0].start == pytest.approx(0.1) and first[0].end == pytest.approx(1.3)
    assert first[0].frame == FRAME
    second = ch.receptions(1.4 + 1e-9)
    assert [(r.receiver, r.end) for r in second] == [(2, pytest.approx(1.4))]


def test_half_duplex_a_talking_node_does_not_hear() -> None:
    ch = AcousticChannel(3, SETTINGS)
    ch.send(0, 0.0, FRAME, LINE)
    ch.send(1, 1.25, FRAME, LINE)  # node 1 starts talking before node 0's packet ended there
    got = {(r.receiver, r.sender): r.outcome for r in ch.receptions(10.0)}
    assert got[(1, 0)] == Outcome.HALF_DUPLEX
    assert got[(0, 1)] == Outcome.RECEIVED  # node 0 finished at 1.2 < 1.25 + 0.1


def test_aloha_overlapping_packets_collide() -> None:
    aloha = AcousticSettings(**{**SETTINGS.__dict__, "mac": Mac.ALOHA})
    ch = AcousticChannel(3, aloha)
    ch.send(0, 0.0, FRAME, LINE)
    ch.send(2, 0.5, FRAME, LINE)  # both reach node 1 during [0.6, 1.3]
    got = {(r.receiver, r.sender): r.outcome for r in ch.receptions(10.0)}
    assert got[(1, 0)] == Outcome.COLLISION and got[(1, 2)] == Outcome.COLLISION
    # node 0 hears node 2 from 0.7 on, while it talks until 1.2
    assert got[(0, 2)] == Outcome.HALF_DUPLEX and got[(2, 0)] == Outcome.HALF_DUPLEX


def test_aloha_opportunities_are_poisson_with_the_cycle_as_mean_and_never_overlap() -> None:
    aloha = AcousticSettings(**{**SETTINGS.__dict__, "mac": Mac.ALOHA, "seed": 3})
    ch = AcousticChannel(3, aloha)
    events = ch.slots(0.0, 3000.0)
    for node in range(3):
        times = np.array([t for t, n in events if n == node])
        gaps = np.diff(times)
        assert gaps.min() >= SETTINGS.packet_time(10) - 1e-12
        assert gaps.mean() == pytest.approx(ch.cycle, rel=0.1)
    again = AcousticChannel(3, aloha).slots(0.0, 3000.0)
    assert again == events


def run_full_tdma(settings: AcousticSettings, n: int, until: float, frame: bytes = FRAME):
    ch = AcousticChannel(n, settings)
    positions = np.column_stack([np.arange(n) * 20.0, np.zeros(n), np.zeros(n)])
    receptions = []
    window = 0.5
    bits = []
    for w in range(int(until / window)):
        t0, t1 = w * window, (w + 1) * window
        for t, node in ch.slots(t0, t1):
            ch.send(node, t, frame, positions)
        receptions += ch.receptions(t1)
        bits.append(ch.wire_bits(t0, t1))
    return ch, receptions, np.array(bits)


def test_tdma_never_exceeds_the_bit_rate_and_nothing_collides() -> None:
    ch, receptions, bits = run_full_tdma(SETTINGS, 4, 200.0)
    per_window = bits.sum(axis=1)
    assert per_window.max() <= SETTINGS.bit_rate * 0.5 + 1e-9
    assert ch.airtime / 200.0 <= 1.0
    assert ch.airtime / 200.0 == pytest.approx(1.2 / 1.4, abs=0.01)
    assert bits.sum() == pytest.approx(ch.bits_sent, abs=SETTINGS.bit_rate * 1.2 * 4)
    assert {r.outcome for r in receptions} == {Outcome.RECEIVED}


def test_loss_rates_bursts_and_range() -> None:
    lossy = AcousticSettings(**{**SETTINGS.__dict__, "loss_probability": 0.3, "seed": 1})
    _, rec, _ = run_full_tdma(lossy, 3, 2000.0)
    lost = np.mean([r.outcome == Outcome.LOST for r in rec])
    n = len(rec)
    assert abs(lost - 0.3) < 4 * math.sqrt(0.3 * 0.7 / n)
    # Gilbert-Elliott: stationary loss enter / (enter + leave), mean burst 1 / leave
    bursty = AcousticSettings(
        **{**SETTINGS.__dict__, "burst_enter": 0.05, "burst_leave": 0.25, "seed": 2}
    )
    _, rec, _ = run_full_tdma(bursty, 2, 4000.0)
    seq = np.array([r.outcome == Outcome.LOST for r in rec if r.receiver == 1])
    assert seq.mean() == pytest.approx(0.05 / 0.30, abs=0.05)
    starts = np.flatnonzero(np.diff(np.concatenate([[0], seq.astype(int)])) == 1)
    assert seq.sum() / len(starts) == pytest.approx(4.0, rel=0.25)
    # range: certain loss beyond the end, none before the start
    ranged = AcousticSettings(
        **{**SETTINGS.__dict__, "loss_range_start": 30.0, "loss_range_end": 50.0}
    )
    _, rec, _ = run_full_tdma(ranged, 4, 100.0)  # nodes 20 m apart in a line
    for r in rec:
        d = 20.0 * abs(r.receiver - r.sender)
        if d < 30.0:
            assert r.outcome == Outcome.RECEIVED
        elif d >= 50.0:
            assert r.outcome == Outcome.LOST


def test_seeded_runs_are_identical_and_bit_errors_are_caught_by_the_codec() -> None:
    codec = PlanCodec(20)
    t = np.arange(1, 21)[:, None] * 0.5
    frame = codec.encode(0, 0, np.hstack([t, 0 * t, -5 + 0 * t, 0 * t, 0 * t]))
    noisy = AcousticSettings(
        **{**SETTINGS.__dict__, "max_payload": 32, "bit_error_rate": 2e-3, "seed": 4}
    )
    _, a, _ = run_full_tdma(noisy, 3, 300.0, frame)
    _, b, _ = run_full_tdma(noisy, 3, 300.0, frame)
    assert a == b
    results = [codec.decode(r.frame) for r in a]
    corrupt = sum(x == DecodeError.CHECKSUM for x in results)
    intact = sum(r.frame == frame for r in a)
    assert corrupt == len(a) - intact > 0  # every damaged frame is dropped, every intact kept


def test_bad_settings_are_value_errors() -> None:
    with pytest.raises(ValueError, match="bit_rate"):
        AcousticSettings(bit_rate=0.0)
    with pytest.raises(ValueError, match="slot"):
        AcousticSettings(slot=0.01)
    with pytest.raises(ValueError, match="loss_probability"):
        AcousticSettings(loss_probability=1.5)
    with pytest.raises(ValueError, match="loss_range"):
        AcousticSettings(loss_range_start=50.0, loss_range_end=10.0)
    with pytest.raises(ValueError, match="order"):
        AcousticChannel(3, AcousticSettings(order=(0, 1, 1)))
    with pytest.raises(ValueError, match="frame"):
        AcousticChannel(2, SETTINGS).send(0, 0.0, bytes(11), LINE[:2])
