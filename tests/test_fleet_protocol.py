"""The fleet's wire format (docs/protocol.md): ROS 2 messages read back with rosbags, exchange
frames round-tripped, and every decoder fed garbage (dropped and counted, never raised)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("zenoh")
pytest.importorskip("rosbags")

from hypothesis import given, settings
from hypothesis import strategies as st

from auvdmpc.fleet import protocol as p
from auvdmpc.fleet.protocol import DropCounter, DropReason, FrameKind, RecordFlag, RecordType
from auvdmpc.fleet.session import parse_endpoint

ETA = np.array([12.5, -3.25, 40.0, 0.3, -2.0])
NU = np.array([1.5, -0.2, 0.05, 0.01, -0.03])
TAU = np.array([120.0, -15.0, 3.5, -8.0, 22.0])


def _ros(payload: bytes, msgtype: str):
    """Decode with rosbags directly (the reference reader, not our decoder)."""
    return p.typestore().deserialize_cdr(payload, msgtype)


def test_odometry_fields_follow_the_5dof_mapping():
    msg = _ros(p.encode_state(2, 12.5, ETA, NU), p.ODOMETRY)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 500_000_000)
    assert msg.header.frame_id == "auvdmpc/1"
    assert msg.child_frame_id == "auvdmpc/1/auv3"
    pos = msg.pose.pose.position
    assert (pos.x, pos.y, pos.z) == tuple(ETA[:3])
    q = msg.pose.pose.orientation
    # roll 0, pitch theta, yaw psi: the rotation of (1, 0, 0) is the body's x axis
    theta, psi = ETA[3], ETA[4]
    x_axis = np.array(
        [
            1 - 2 * (q.y**2 + q.z**2),
            2 * (q.x * q.y + q.w * q.z),
            2 * (q.x * q.z - q.w * q.y),
        ]
    )
    expected = [math.cos(theta) * math.cos(psi), math.cos(theta) * math.sin(psi), -math.sin(theta)]
    np.testing.assert_allclose(x_axis, expected, atol=1e-15)
    # no roll: the body's y axis stays horizontal
    assert abs(2 * (q.y * q.z + q.w * q.x)) < 1e-15
    tw = msg.twist.twist
    assert (tw.linear.x, tw.linear.y, tw.linear.z) == tuple(NU[:3])
    assert (tw.angular.x, tw.angular.y, tw.angular.z) == (0.0, NU[3], NU[4])


def test_wrench_and_path_fields():
    w = _ros(p.encode_wrench(0, 3.0, TAU), p.WRENCH)
    assert w.header.frame_id == "auvdmpc/1/auv1"
    assert (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z) == tuple(TAU[:3])
    assert (w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z) == (0.0, TAU[3], TAU[4])
    plan = np.stack([ETA + m for m in range(4)])
    path = _ros(p.encode_plan(1, 2.0, 0.5, plan), p.PATH)
    assert path.header.frame_id == "auvdmpc/1"
    assert len(path.poses) == 4
    stamps = [ps.header.stamp.sec + 1e-9 * ps.header.stamp.nanosec for ps in path.poses]
    np.testing.assert_allclose(stamps, [2.5, 3.0, 3.5, 4.0])
    assert [ps.pose.position.x for ps in path.poses] == list(plan[:, 0])


def test_our_decoders_invert_the_encoders():
    drops = DropCounter()
    state = p.decode_state(p.encode_state(2, 1.0, ETA, NU), 2, drops)
    assert state is not None
    np.testing.assert_allclose(state.eta, ETA, rtol=0, atol=1e-14)
    assert np.array_equal(state.nu, NU)
    wrench = p.decode_wrench(p.encode_wrench(2, 1.0, TAU), 2, drops)
    assert wrench is not None and np.array_equal(wrench.tau, TAU)
    plan = p.decode_plan(p.encode_plan(2, 1.0, 0.5, ETA[None, :]), 2, drops)
    assert plan is not None and plan.times.tolist() == [1.5]
    assert p.decode_clock(p.encode_clock(7.25), drops) == 7.25
    assert drops.total == 0


def test_wrong_sender_and_wrong_version_are_dropped_and_counted():
    drops = DropCounter()
    assert p.decode_wrench(p.encode_wrench(0, 1.0, TAU), 1, drops) is None
    assert drops.counts["wrench:sender"] == 1
    other = p.encode_wrench(0, 1.0, TAU).replace(b"auvdmpc/1/auv1", b"auvdmpc/2/auv1")
    assert p.decode_wrench(other, 0, drops) is None
    assert drops.counts["wrench:version"] == 1
    nan_state = p.encode_state(0, 1.0, ETA, np.array([np.nan, 0, 0, 0, 0]))
    assert p.decode_state(nan_state, 0, drops) is None
    assert drops.counts["state:non_finite"] == 1


def _frame() -> p.Frame:
    return p.Frame(
        FrameKind.INPUT,
        3,
        17,
        (
            p.Record(RecordType.MEASUREMENT, np.concatenate([ETA, NU])[None, :], 3, 17),
            p.Record(RecordType.SAMPLES, np.arange(50.0).reshape(5, 10), 3, 16),
            p.Record(RecordType.PLAN, np.ones((20, 5)), p.LEADER_SENDER, 17, RecordFlag.LEADER),
            p.Record(
                RecordType.PLAN, np.zeros((20, 5)), 1, 16, RecordFlag.NEIGHBOUR | RecordFlag.NEAR
            ),
            p.Record(RecordType.CODED, p.NO_DATA, 2, 15, RecordFlag.NEAR, bytes(range(32))),
            p.Record(RecordType.BOUNDS, np.array([[0.0, 0.25, 0.5]]), 3, 17),
        ),
        123456789,
    )


def test_frames_round_trip_exactly():
    frame = _frame()
    got = p.decode_frame(p.encode_frame(frame), FrameKind.INPUT, 3, DropCounter())
    assert got is not None
    assert (got.kind, got.vehicle, got.period, got.sent_ns) == (FrameKind.INPUT, 3, 17, 123456789)
    assert len(got.records) == len(frame.records)
    for a, b in zip(got.records, frame.records, strict=True):
        assert (a.type, a.sender, a.stamp, a.flags) == (b.type, b.sender, b.stamp, b.flags)
        assert np.array_equal(a.data, b.data) and a.raw == b.raw


@pytest.mark.parametrize(("rows", "cols"), [(2, 16), (1, 0), (1, p.MAX_RAW + 1)])
def test_byte_records_of_another_shape_are_dropped(rows, cols):
    """A CODED record is one row of 1..MAX_RAW bytes (docs/protocol.md)."""
    head = p._HEADER.pack(p.MAGIC, p.VERSION, 1, 0, 3, 1, 17, 0)
    rec = p._RECORD.pack(int(RecordType.CODED), 0, 1, 16, rows, cols) + bytes(rows * cols)
    drops = DropCounter()
    assert p.decode_frame(head + rec, FrameKind.INPUT, 3, drops) is None
    assert drops.counts == {"input:garbage": 1}


@pytest.mark.parametrize(
    ("mutate", "reason"),
    [
        (lambda b: b[:10], DropReason.TRUNCATED),
        (lambda b: b[:-8], DropReason.TRUNCATED),
        (lambda b: b + b"\0", DropReason.GARBAGE),
        (lambda b: b"XXXX" + b[4:], DropReason.GARBAGE),
        (lambda b: b[:4] + (p.VERSION - 1).to_bytes(2, "little") + b[6:], DropReason.VERSION),
        (lambda b: b[:4] + (p.VERSION + 1).to_bytes(2, "little") + b[6:], DropReason.VERSION),
        (lambda b: b + bytes(p.MAX_PAYLOAD), DropReason.OVERSIZED),
    ],
)
def test_bad_frames_are_dropped_with_their_reason(mutate, reason):
    drops = DropCounter()
    assert p.decode_frame(mutate(p.encode_frame(_frame())), FrameKind.INPUT, 3, drops) is None
    assert drops.counts == {f"input:{reason.value}": 1}


def test_frames_of_another_vehicle_or_direction_are_dropped():
    drops = DropCounter()
    payload = p.encode_frame(_frame())
    assert p.decode_frame(payload, FrameKind.INPUT, 2, drops) is None
    assert p.decode_frame(payload, FrameKind.OUTPUT, 3, drops) is None
    assert drops.counts == {"input:sender": 1, "output:sender": 1}


def test_non_finite_frames_are_dropped():
    bad = _frame()._replace(records=(p.Record(RecordType.FORCE, np.array([[np.inf, 0, 0, 0, 0]])),))
    drops = DropCounter()
    assert p.decode_frame(p.encode_frame(bad), FrameKind.INPUT, 3, drops) is None
    assert drops.counts == {"input:non_finite": 1}


def _every_decoder(payload: bytes, drops: DropCounter) -> list[object]:
    return [
        p.decode_frame(payload, FrameKind.INPUT, 0, drops),
        p.decode_frame(payload, FrameKind.OUTPUT, 0, drops),
        p.decode_state(payload, 0, drops),
        p.decode_wrench(payload, 0, drops),
        p.decode_plan(payload, 0, drops),
        p.decode_clock(payload, drops),
    ]


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_fuzz_random_bytes_never_raise(payload):
    drops = DropCounter()
    results = _every_decoder(payload, drops)
    # whatever was refused was counted, once
    assert drops.total == sum(r is None for r in results)


_VALID = [
    p.encode_frame(_frame()),
    p.encode_state(0, 1.0, ETA, NU),
    p.encode_wrench(0, 1.0, TAU),
    p.encode_plan(0, 1.0, 0.5, np.ones((3, 5))),
    p.encode_clock(1.0),
]


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from(_VALID),
    st.integers(min_value=0, max_value=10_000),
    st.integers(min_value=0, max_value=255),
    st.integers(min_value=0, max_value=2_000),
)
def test_fuzz_corrupted_valid_payloads_never_raise(payload, at, byte, cut):
    corrupt = bytearray(payload)
    corrupt[at % len(corrupt)] = byte
    for data in (bytes(corrupt), payload[: cut % (len(payload) + 1)]):
        _every_decoder(data, DropCounter())


def test_endpoints_are_checked():
    assert parse_endpoint("tcp/127.0.0.1:7447") == "tcp/127.0.0.1:7447"
    for bad in ("udp/1.2.3.4:1", "tcp/host", "tcp/:80", "tcp/h:0", "tcp/h:99999"):
        with pytest.raises(ValueError, match="endpoint"):
            parse_endpoint(bad)
    with pytest.raises(ValueError, match="fleet"):
        p.validate_fleet_name("a/b")
