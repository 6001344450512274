"""Plan messages as bytes on the wire: a compact, checked, error-bounded frame.

A plan y(k+1..k+Np) (eq. (23), :class:`auvdmpc.network.Message`) is sent as

=========  ======  ===================================================================
field      bits    meaning
=========  ======  ===================================================================
version    4       :data:`FRAME_VERSION`; another version is a foreign frame
active     1       ``Message.active``
samples    5       Np - 1 (plans of 1..32 samples)
sender     6       AUV index 0..62, :data:`SENDER_LEADER` (63) for the leader/surface
stamp      12      period k modulo 4096 (:func:`unwrap_stamp` recovers k at the receiver)
bound      8       the reconstruction error bound (:func:`bound_code`), metres
payload    ...     anchor and Chebyshev coefficients (below), bit-packed, big-endian
crc        16      CRC-16/CCITT-FALSE (``binascii.crc_hqx``, init 0xFFFF) of all bytes before
=========  ======  ===================================================================

Payload: the first planned sample is the anchor, (x, y, z) in steps of
``anchor_resolution`` as signed ``anchor_bits`` integers, theta and wrapped psi in
``angle_bits`` over [-pi, pi). Each of the five columns is then the anchor plus
``sum_j c_j (T_j(s) - T_j(-1))``, j = 1..degree, T_j the Chebyshev polynomials and
s in [-1, 1] the sample's place in the horizon (every basis function vanishes at the
first sample, which the anchor already carries). The coefficients come from a least-squares
fit, and are quantised one after the other with the later ones re-fitted to the residual
of the earlier ones; each column has one step 2^e (e in 0..7, 3 bits) times
``position_unit`` or ``angle_unit``, the smallest that holds its coefficients.

The encoder decodes its own frame and writes the largest position error over the
horizon, rounded up to the next :func:`bound_value`, into ``bound``: a receiver knows the
sender's plan to within that distance (docs/communication.md "Codec"). Decoding never
raises: a frame that is truncated, oversized, foreign (version, layout) or fails its
checksum is ``None`` (:class:`DecodeError` says which, for the counters).
"""

from __future__ import annotations

import binascii
import math
from dataclasses import dataclass
from enum import StrEnum
from functools import cached_property
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Wire format version (the frame's first 4 bits).
FRAME_VERSION = 1
#: Sender field of the virtual leader's (or a surface node's) frames.
SENDER_LEADER = 63
#: Largest AUV index a frame can carry.
MAX_SENDER = SENDER_LEADER - 1
#: Stamps are sent modulo this many periods.
STAMP_MODULUS = 1 << 12
#: Longest plan a frame carries (5 bits of Np - 1).
MAX_SAMPLES = 32
_HEADER_BITS = 4 + 1 + 5 + 6 + 12 + 8
_CRC_BYTES = 2
_EXPONENT_BITS = 3
#: Bound codes: 0 is an exact plan, 1..254 grow geometrically from BOUND_MIN to BOUND_MAX,
#: 255 is "no bound" (infinite).
BOUND_MIN = 1e-3
BOUND_MAX = 20.0
_BOUND_RATIO = (BOUND_MAX / BOUND_MIN) ** (1.0 / 253.0)
BOUND_NONE = 255


class DecodeError(StrEnum):
    """Why a frame was dropped (counted as ``messages_corrupt``)."""

    TRUNCATED = "truncated"
    OVERSIZED = "oversized"
    CHECKSUM = "checksum"
    VERSION = "version"
    LAYOUT = "layout"


class DecodedPlan(NamedTuple):
    """What a receiver gets from a frame."""

    sender: int
    """AUV index, or :data:`SENDER_LEADER`."""
    stamp_mod: int
    """Period of the plan modulo :data:`STAMP_MODULUS` (see :func:`unwrap_stamp`)."""
    active: bool
    y_plan: FloatArray
    """Reconstructed plan, (Np, 5), psi wrapped at the first sample."""
    bound: float
    """The sender's reconstruction error bound on positions, metres (inf: none)."""


def bound_value(code: int) -> float:
    """The bound (m) a code stands for: 0, geometric from BOUND_MIN to BOUND_MAX, inf."""
    if code <= 0:
        return 0.0
    if code >= BOUND_NONE:
        return math.inf
    return BOUND_MIN * _BOUND_RATIO ** (code - 1)


def bound_code(error: float) -> int:
    """The smallest code whose :func:`bound_value` is >= ``error`` (255 if none is)."""
    if not error > 0.0:
        return 0 if error == 0.0 else BOUND_NONE  # NaN: no bound
    if error > BOUND_MAX:
        return BOUND_NONE
    code = max(1, math.ceil(math.log(error / BOUND_MIN) / math.log(_BOUND_RATIO) + 1.0 - 1e-9))
    while bound_value(code) < error:  # guard the logarithm's rounding
        code += 1
    return min(code, BOUND_NONE)


def unwrap_stamp(stamp_mod: int, now: int) -> int:
    """The period <= ``now`` congruent to ``stamp_mod`` (a frame is never from the future).

    Correct while messages are younger than :data:`STAMP_MODULUS` periods (34 min at
    0.5 s); an older one would be read as that much younger.
    """
    return now - ((now - stamp_mod) % STAMP_MODULUS)


@dataclass(frozen=True)
class CodecSettings:
    """Layout of the payload; sender and receivers must share it (docs/communication.md).

    The defaults make a 32-byte frame (:attr:`PlanCodec.frame_bytes`; the length does not
    depend on Np); anchors within +-2.6 km of the origin; measured errors on the paper
    scenario's plans in docs/communication.md "Codec".
    """

    position_bits: tuple[int, ...] = (10, 8, 6, 5, 3)
    """Signed bits of the Chebyshev coefficients j = 1, 2, ... of x, y and z."""
    angle_bits: tuple[int, ...] = (5, 4)
    """Signed bits of the coefficients of theta and psi."""
    anchor_bits: int = 19
    """Signed bits of the anchor's x, y, z (range +-2^(bits-1) anchor_resolution)."""
    anchor_resolution: float = 0.01
    """m per anchor step."""
    anchor_angle_bits: int = 8
    """Bits of the anchor's theta and psi over [-pi, pi)."""
    position_unit: float = 0.001
    """m: the finest coefficient step (times 2^e, e = 0..7)."""
    angle_unit: float = 0.001
    """rad: the finest angle coefficient step (times 2^e, e = 0..7)."""

    def __post_init__(self) -> None:
        for name in ("position_bits", "angle_bits"):
            bits = getattr(self, name)
            if not bits or any(not 2 <= b <= 24 for b in bits):
                raise ValueError(f"{name}: expected 1 or more integers in [2, 24], got {bits!r}")
        if not 8 <= self.anchor_bits <= 32:
            raise ValueError(f"anchor_bits: expected an integer in [8, 32], got {self.anchor_bits}")
        if not 4 <= self.anchor_angle_bits <= 16:
            raise ValueError(
                f"anchor_angle_bits: expected an integer in [4, 16], got {self.anchor_angle_bits}"
            )
        for name in ("anchor_resolution", "position_unit", "angle_unit"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a finite value > 0, got {value!r}")

    @property
    def payload_bits(self) -> int:
        """Bits of the anchor, exponents and coefficients."""
        return (
            3 * self.anchor_bits
            + 2 * self.anchor_angle_bits
            + 5 * _EXPONENT_BITS
            + 3 * sum(self.position_bits)
            + 2 * sum(self.angle_bits)
        )


def _basis(n: int, degree: int) -> FloatArray:
    """(n, degree) Chebyshev basis T_j(s) - T_j(-1), j = 1..degree, on n samples."""
    s = np.linspace(-1.0, 1.0, n) if n > 1 else np.zeros(1)
    out = np.empty((n, degree))
    prev, cur = np.ones(n), s.copy()
    for j in range(1, degree + 1):
        out[:, j - 1] = cur - (-1.0) ** j
        prev, cur = cur, 2.0 * s * cur - prev
    return out


class _BitWriter:
    __slots__ = ("acc", "n")

    def __init__(self) -> None:
        self.acc = 0
        self.n = 0

    def put(self, value: int, bits: int) -> None:
        self.acc = (self.acc << bits) | (value & ((1 << bits) - 1))
        self.n += bits

    def to_bytes(self) -> bytes:
        pad = -self.n % 8
        return (self.acc << pad).to_bytes((self.n + pad) // 8, "big")


class _BitReader:
    __slots__ = ("acc", "left")

    def __init__(self, data: bytes) -> None:
        self.acc = int.from_bytes(data, "big")
        self.left = 8 * len(data)

    def get(self, bits: int) -> int:
        self.left -= bits
        return (self.acc >> self.left) & ((1 << bits) - 1)

    def signed(self, bits: int) -> int:
        v = self.get(bits)
        return v - (1 << bits) if v >> (bits - 1) else v


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class PlanCodec:
    """Encoder and decoder of plan frames of ``n_samples`` samples (see the module text)."""

    def __init__(self, n_samples: int, settings: CodecSettings | None = None) -> None:
        if not 1 <= n_samples <= MAX_SAMPLES:
            raise ValueError(
                f"n_samples: expected an integer in [1, {MAX_SAMPLES}], got {n_samples}"
            )
        self.n_samples = n_samples
        self.settings = settings or CodecSettings()
        s = self.settings
        self._bits = [s.position_bits] * 3 + [s.angle_bits] * 2
        self._units = [s.position_unit] * 3 + [s.angle_unit] * 2
        self._basis = [_basis(n_samples, len(b)) for b in self._bits]
        # least-squares fit of the orders j.. (the later ones re-fitted), per column
        self._pinv = [
            [np.linalg.pinv(basis[:, j:]) for j in range(basis.shape[1])] for basis in self._basis
        ]
        self._angle_step = 2.0 * math.pi / (1 << s.anchor_angle_bits)

    @cached_property
    def frame_bytes(self) -> int:
        """Length of every frame of this codec (header, payload, checksum)."""
        return -(-(_HEADER_BITS + self.settings.payload_bits) // 8) + _CRC_BYTES

    # -- encoding --------------------------------------------------------------------------
    def _quantise_column(self, r: FloatArray, c: int) -> tuple[int, list[int]]:
        """Exponent and integer coefficients of column residual ``r`` (anchor removed)."""
        basis = self._basis[c]
        bits = self._bits[c]
        pinv = self._pinv[c]
        coef = pinv[0] @ r
        peak = max(abs(float(x)) / ((1 << (b - 1)) - 1) for x, b in zip(coef, bits, strict=True))
        ratio = peak / self._units[c]
        e = 0 if ratio <= 1.0 else min(7, math.ceil(math.log2(ratio) - 1e-12))
        step = self._units[c] * (1 << e)
        q: list[int] = []
        rest = r
        for j, b in enumerate(bits):
            lim = (1 << (b - 1)) - 1
            if j > 0:  # re-fit what is left with the orders left
                cj = float(pinv[j][0] @ rest)
            else:
                cj = float(coef[0])
            qj = min(max(round(cj / step), -lim), lim)
            q.append(qj)
            rest = rest - qj * step * basis[:, j]
        return e, q

    def encode(self, sender: int, stamp: int, y_plan: FloatArray, active: bool = True) -> bytes:
        """The frame of a plan; its bound is the exact error of :meth:`decode` on it.

        Raises
        ------
        ValueError
            For a sender outside 0..62 (or :data:`SENDER_LEADER`), a negative stamp, or a
            plan that is not (n_samples, 5) and finite.
        """
        y = np.asarray(y_plan, dtype=np.float64)
        if y.shape != (self.n_samples, 5) or not np.isfinite(y).all():
            raise ValueError(
                f"y_plan: expected a finite ({self.n_samples}, 5) array, got {y.shape}"
            )
        if not (0 <= sender <= MAX_SENDER or sender == SENDER_LEADER):
            raise ValueError(f"sender: expected 0..{MAX_SENDER} or {SENDER_LEADER}, got {sender}")
        if stamp < 0:
            raise ValueError(f"stamp: expected an integer >= 0, got {stamp}")
        s = self.settings
        lim = (1 << (s.anchor_bits - 1)) - 1
        half = 1 << (s.anchor_angle_bits - 1)
        anchor_q = [
            min(max(round(float(y[0, c]) / s.anchor_resolution), -lim), lim) for c in range(3)
        ]
        anchor_a = [
            round(_wrap(float(y[0, c])) / self._angle_step) % (2 * half) for c in (3, 4)
        ]  # two's complement over [-pi, pi): pi wraps to -pi
        payload = _BitWriter()
        for v in anchor_q:
            payload.put(v, s.anchor_bits)
        for v in anchor_a:
            payload.put(v, s.anchor_angle_bits)
        anchor = self._anchor(anchor_q, [a - 2 * half if a >= half else a for a in anchor_a])
        # psi's residual is taken from the sender's unwrapped first sample (continuous)
        base = anchor.copy()
        base[3:] = y[0, 3:]
        for c in range(5):
            e, q = self._quantise_column(y[:, c] - base[c], c)
            payload.put(e, _EXPONENT_BITS)
            for v, b in zip(q, self._bits[c], strict=True):
                payload.put(v, b)
        body = payload
        frame = self._frame(sender, stamp, active, 0, body)
        decoded = self._decode_checked(frame)
        err = float(np.sqrt(((decoded.y_plan[:, :3] - y[:, :3]) ** 2).sum(axis=1)).max())
        return self._frame(sender, stamp, active, bound_code(err), body)

    def _frame(
        self, sender: int, stamp: int, active: bool, code: int, payload: _BitWriter
    ) -> bytes:
        head = _BitWriter()
        head.put(FRAME_VERSION, 4)
        head.put(int(active), 1)
        head.put(self.n_samples - 1, 5)
        head.put(sender, 6)
        head.put(stamp % STAMP_MODULUS, 12)
        head.put(code, 8)
        head.put(payload.acc, payload.n)
        data = head.to_bytes()
        return data + binascii.crc_hqx(data, 0xFFFF).to_bytes(2, "big")

    def _anchor(self, q: list[int], a: list[int]) -> FloatArray:
        s = self.settings
        return np.array([v * s.anchor_resolution for v in q] + [v * self._angle_step for v in a])

    # -- decoding --------------------------------------------------------------------------
    def check(self, frame: bytes) -> DecodeError | None:
        """Why ``frame`` cannot be decoded, or None if it can."""
        n = self.frame_bytes
        if len(frame) < n:
            return DecodeError.TRUNCATED
        if len(frame) > n:
            return DecodeError.OVERSIZED
        if binascii.crc_hqx(frame[:-_CRC_BYTES], 0xFFFF) != int.from_bytes(frame[-2:], "big"):
            return DecodeError.CHECKSUM
        if frame[0] >> 4 != FRAME_VERSION:
            return DecodeError.VERSION
        samples = ((frame[0] & 0x07) << 2 | frame[1] >> 6) + 1
        if samples != self.n_samples:
            return DecodeError.LAYOUT
        return None

    def decode(self, frame: bytes) -> DecodedPlan | DecodeError:
        """The plan a frame carries, or why it was dropped; never raises."""
        try:
            data = bytes(frame)
        except (TypeError, ValueError):
            return DecodeError.TRUNCATED
        why = self.check(data)
        if why is not None:
            return why
        return self._decode_checked(data)

    def _decode_checked(self, frame: bytes) -> DecodedPlan:
        s = self.settings
        r = _BitReader(frame[:-_CRC_BYTES])
        r.get(4)
        active = bool(r.get(1))
        r.get(5)
        sender = r.get(6)
        stamp = r.get(12)
        code = r.get(8)
        q = [r.signed(s.anchor_bits) for _ in range(3)]
        a = [r.signed(s.anchor_angle_bits) for _ in range(2)]
        y = np.empty((self.n_samples, 5))
        y[:] = self._anchor(q, a)
        for c in range(5):
            step = self._units[c] * (1 << r.get(_EXPONENT_BITS))
            coef = np.array([r.signed(b) for b in self._bits[c]], dtype=np.float64) * step
            y[:, c] += self._basis[c] @ coef
        return DecodedPlan(sender, stamp, active, y, bound_value(code))


__all__ = [
    "BOUND_NONE",
    "FRAME_VERSION",
    "MAX_SENDER",
    "SENDER_LEADER",
    "STAMP_MODULUS",
    "CodecSettings",
    "DecodeError",
    "DecodedPlan",
    "PlanCodec",
    "bound_code",
    "bound_value",
    "unwrap_stamp",
]
