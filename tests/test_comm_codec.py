"""The plan codec: exact header fields, bounded reconstruction, and a frame that is
corrupted, truncated, oversized or foreign is dropped, never raised (docs/communication.md)."""

from __future__ import annotations

import binascii
import math

import numpy as np
import pytest

from auvdmpc.comm.codec import (
    BOUND_NONE,
    SENDER_LEADER,
    STAMP_MODULUS,
    CodecSettings,
    DecodedPlan,
    DecodeError,
    PlanCodec,
    bound_code,
    bound_value,
    unwrap_stamp,
)

NP = 20
TS = 0.5


def turning_plan(rng: np.random.Generator, x0: float = 120.0) -> np.ndarray:
    """A vehicle at 1-1.5 m/s on an arc (yaw rate up to 0.1 rad/s), diving slowly."""
    t = TS * np.arange(1, NP + 1)
    speed = rng.uniform(1.0, 1.5)
    r = rng.uniform(-0.1, 0.1)
    psi0 = rng.uniform(-math.pi, math.pi)
    psi = psi0 + r * t
    y = np.zeros((NP, 5))
    # exact integral of a constant-speed arc
    if abs(r) > 1e-9:
        y[:, 0] = x0 + speed / r * (np.sin(psi) - np.sin(psi0))
        y[:, 1] = -40.0 - speed / r * (np.cos(psi) - np.cos(psi0))
    else:
        y[:, 0] = x0 + speed * t * np.cos(psi0)
        y[:, 1] = -40.0 + speed * t * np.sin(psi0)
    y[:, 2] = -5.0 - 0.05 * t
    y[:, 3] = 0.02 * np.sin(0.3 * t)
    y[:, 4] = psi
    return y


def position_error(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a[:, :3] - b[:, :3], axis=1).max())


def test_default_frame_fits_one_micromodem_frame() -> None:
    assert PlanCodec(NP).frame_bytes <= 32


def test_round_trip_header_and_bounded_error() -> None:
    codec = PlanCodec(NP)
    rng = np.random.default_rng(1)
    for n in range(200):
        y = turning_plan(rng)
        frame = codec.encode(sender=n % 17, stamp=5000 + n, y_plan=y, active=n % 2 == 0)
        assert len(frame) == codec.frame_bytes
        got = codec.decode(frame)
        assert isinstance(got, DecodedPlan)
        assert got.sender == n % 17
        assert got.stamp_mod == (5000 + n) % STAMP_MODULUS
        assert got.active == (n % 2 == 0)
        err = position_error(got.y_plan, y)
        # the carried bound is the error, rounded up to the next code (< 4 % above it)
        assert err <= got.bound <= max(1.04 * err, 1e-3)
        assert err < 0.05
        # psi is wrapped at the first sample: equal modulo 2 pi, and continuous after it
        dpsi = np.angle(np.exp(1j * (got.y_plan[:, 4] - y[:, 4])))
        assert np.abs(dpsi).max() < 0.06  # 8-bit anchor (+-12 mrad), 5-bit slope
        assert np.abs(np.diff(got.y_plan[:, 4])).max() < 0.2


def test_bound_codes_round_up() -> None:
    assert bound_code(0.0) == 0 and bound_value(0) == 0.0
    assert bound_code(math.nan) == BOUND_NONE and bound_value(BOUND_NONE) == math.inf
    assert bound_code(1e3) == BOUND_NONE
    for e in np.geomspace(1e-4, 19.9, 500):
        code = bound_code(float(e))
        assert bound_value(code) >= e
        assert code <= 1 or bound_value(code - 1) < e


def test_stamp_wraps_around() -> None:
    assert unwrap_stamp(4095 % STAMP_MODULUS, 4100) == 4095
    assert unwrap_stamp(3, 4100) == 4099
    assert unwrap_stamp(7, 7) == 7
    assert unwrap_stamp(STAMP_MODULUS - 1, STAMP_MODULUS + 2) == STAMP_MODULUS - 1
    codec = PlanCodec(NP)
    y = turning_plan(np.random.default_rng(0))
    got = codec.decode(codec.encode(3, 3 * STAMP_MODULUS + 11, y))
    assert isinstance(got, DecodedPlan)
    assert unwrap_stamp(got.stamp_mod, 3 * STAMP_MODULUS + 14) == 3 * STAMP_MODULUS + 11


def test_leader_sender_and_far_anchor() -> None:
    codec = PlanCodec(NP)
    y = turning_plan(np.random.default_rng(4), x0=-4000.0)
    got = codec.decode(codec.encode(SENDER_LEADER, 0, y))
    assert isinstance(got, DecodedPlan) and got.sender == SENDER_LEADER
    assert position_error(got.y_plan, y) <= got.bound


def test_anchor_beyond_range_is_clipped_and_the_bound_says_so() -> None:
    codec = PlanCodec(NP)
    y = turning_plan(np.random.default_rng(5), x0=1e5)  # beyond +-5.2 km of the anchor
    got = codec.decode(codec.encode(0, 0, y))
    assert isinstance(got, DecodedPlan)
    assert got.bound == math.inf  # the error exceeds every finite code


def test_bad_plans_are_value_errors() -> None:
    codec = PlanCodec(NP)
    y = turning_plan(np.random.default_rng(0))
    with pytest.raises(ValueError, match="y_plan"):
        codec.encode(0, 0, y[:5])
    bad = y.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="y_plan"):
        codec.encode(0, 0, bad)
    with pytest.raises(ValueError, match="sender"):
        codec.encode(64, 0, y)
    with pytest.raises(ValueError, match="stamp"):
        codec.encode(0, -1, y)
    with pytest.raises(ValueError, match="n_samples"):
        PlanCodec(33)
    with pytest.raises(ValueError, match="position_bits"):
        CodecSettings(position_bits=())


def test_every_single_bit_flip_and_truncation_is_dropped() -> None:
    codec = PlanCodec(NP)
    frame = codec.encode(2, 77, turning_plan(np.random.default_rng(2)))
    for bit in range(8 * len(frame)):
        flipped = bytearray(frame)
        flipped[bit // 8] ^= 1 << (bit % 8)
        assert codec.decode(bytes(flipped)) == DecodeError.CHECKSUM  # CRC-16 finds them all
    for n in range(len(frame)):
        assert codec.decode(frame[:n]) == DecodeError.TRUNCATED
    assert codec.decode(frame + b"\x00") == DecodeError.OVERSIZED


def _resealed(body: bytes) -> bytes:
    return body + binascii.crc_hqx(body, 0xFFFF).to_bytes(2, "big")


def test_foreign_frames_with_a_valid_checksum_are_dropped() -> None:
    codec = PlanCodec(NP)
    frame = codec.encode(2, 77, turning_plan(np.random.default_rng(3)))
    other_version = _resealed(bytes([(frame[0] & 0x0F) | 0x20]) + frame[1:-2])
    assert codec.decode(other_version) == DecodeError.VERSION
    other = PlanCodec(NP - 1)
    short = other.encode(2, 77, turning_plan(np.random.default_rng(3))[:-1])
    padded = _resealed(short[:-2] + bytes(codec.frame_bytes - len(short)))
    assert codec.decode(padded) == DecodeError.LAYOUT
    sender_63_is_leader = codec.decode(
        codec.encode(SENDER_LEADER, 1, turning_plan(np.random.default_rng(3)))
    )
    assert isinstance(sender_63_is_leader, DecodedPlan)


def test_fuzz_random_bytes_never_raise() -> None:
    codec = PlanCodec(NP)
    rng = np.random.default_rng(11)
    frame = codec.encode(1, 5, turning_plan(rng))
    accepted = 0
    for _ in range(3000):
        kind = rng.integers(3)
        if kind == 0:
            data = rng.bytes(int(rng.integers(0, 80)))
        elif kind == 1:
            data = bytearray(frame)
            for _ in range(int(rng.integers(1, 20))):
                data[int(rng.integers(len(data)))] ^= int(rng.integers(1, 256))
            data = bytes(data)
        else:
            data = frame[: int(rng.integers(0, len(frame)))]
        got = codec.decode(data)
        if isinstance(got, DecodedPlan):
            accepted += 1
            assert np.isfinite(got.y_plan).all()
        else:
            assert isinstance(got, DecodeError)
    # a random 32-byte frame passes CRC-16 and the header once in ~1e6: never here
    assert accepted == 0
    assert isinstance(codec.decode(bytearray(frame)), DecodedPlan)
    assert codec.decode("not bytes") == DecodeError.TRUNCATED  # type: ignore[arg-type]
