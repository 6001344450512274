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
from typing import NamedTuple

import numpy as np
from numba import njit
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

    def fields(self) -> tuple[list[int], list[bool]]:
        """Width and signedness of every field before the checksum, in order."""
        widths = [4, 1, 5, 6, 12, 8] + [self.anchor_bits] * 3 + [self.anchor_angle_bits] * 2
        signed = [False] * 6 + [True] * 5
        for bits, columns in ((self.position_bits, 3), (self.angle_bits, 2)):
            widths += [_EXPONENT_BITS, *bits] * columns
            signed += [False, *[True] * len(bits)] * columns
        return widths, signed

    @property
    def frame_bytes(self) -> int:
        """Length of every frame of this layout (header, payload, checksum), any Np."""
        return -(-sum(self.fields()[0]) // 8) + _CRC_BYTES


def _basis(n: int, degree: int) -> FloatArray:
    """(n, degree) Chebyshev basis T_j(s) - T_j(-1), j = 1..degree, on n samples."""
    s = np.linspace(-1.0, 1.0, n) if n > 1 else np.zeros(1)
    out = np.empty((n, degree))
    prev, cur = np.ones(n), s.copy()
    for j in range(1, degree + 1):
        out[:, j - 1] = cur - (-1.0) ** j
        prev, cur = cur, 2.0 * s * cur - prev
    return out


@njit(cache=True)
def _add_column(
    plan: FloatArray, col: int, basis: FloatArray, e: int, q: NDArray[np.int64], unit: float
) -> None:
    """plan[:, col] += sum_j q[j] 2^e unit basis[:, j] (the encoder's and the decoder's)."""
    step = unit * 2.0**e
    for m in range(basis.shape[0]):
        acc = 0.0
        for j in range(basis.shape[1]):
            acc += basis[m, j] * (q[j] * step)
        plan[m, col] += acc


@njit(cache=True)
def _code_group(
    y: FloatArray, base: FloatArray, first: int, count: int, fit: FloatArray,
    refit: FloatArray, basis: FloatArray, lims: FloatArray, unit: float,
    values: NDArray[np.int64], f: int, plan: FloatArray,
) -> int:  # fmt: skip
    """Exponent and integer coefficients of columns ``first..first+count`` into
    ``values[f:]``, their reconstruction added to ``plan``; returns the next field.

    The step 2^e unit is the smallest that holds the least-squares coefficients
    (``fit``); each order is then rounded after re-fitting the orders left (``refit[j]``)
    to what the rounded ones before it left over.
    """
    n, d = basis.shape
    rest = np.empty(n)
    for c in range(first, first + count):
        peak = 0.0
        for j in range(d):
            acc = 0.0
            for m in range(n):
                acc += fit[j, m] * (y[m, c] - base[c])
            peak = max(peak, abs(acc) / lims[j])
        peak /= unit
        e = 0 if peak <= 1.0 else min(7, int(np.ceil(np.log2(peak) - 1e-12)))
        step = unit * 2.0**e
        for m in range(n):
            rest[m] = y[m, c] - base[c]
        values[f] = e
        for j in range(d):
            acc = 0.0
            for m in range(n):
                acc += refit[j, m] * rest[m]
            qj = min(max(np.rint(acc / step), -lims[j]), lims[j])
            values[f + 1 + j] = int(qj)
            for m in range(n):
                rest[m] -= basis[m, j] * qj * step
        _add_column(plan, c, basis, e, values[f + 1 : f + 1 + d], unit)
        f += 1 + d
    return f


@njit(cache=True)
def _anchor_into(values: NDArray[np.int64], res: float, astep: float, plan: FloatArray) -> None:
    """Every row of ``plan`` = the anchor of fields 6..10."""
    for m in range(plan.shape[0]):
        for c in range(3):
            plan[m, c] = values[6 + c] * res
        for c in range(2):
            plan[m, 3 + c] = values[9 + c] * astep


@njit(cache=True)
def _encode_plan(
    y: FloatArray, res: float, lim: float, astep: float, ahalf: int,
    pfit: FloatArray, prefit: FloatArray, pbasis: FloatArray, plims: FloatArray, punit: float,
    afit: FloatArray, arefit: FloatArray, abasis: FloatArray, alims: FloatArray, aunit: float,
    values: NDArray[np.int64], plan: FloatArray,
) -> float:  # fmt: skip
    """Fields 6.. of a plan's frame into ``values`` and its reconstruction into ``plan``
    (positions ``p*``, angles ``a*``); returns the largest position error over the horizon."""
    two_pi = 2.0 * np.pi
    for c in range(3):
        values[6 + c] = int(min(max(np.rint(y[0, c] / res), -lim), lim))
    for c in range(2):
        wrapped = (y[0, 3 + c] + np.pi) % two_pi - np.pi
        v = int(np.rint(wrapped / astep)) % (2 * ahalf)  # pi wraps to -pi
        values[9 + c] = v - 2 * ahalf if v >= ahalf else v
    _anchor_into(values, res, astep, plan)
    # residuals from the quantised anchor (the fit absorbs part of its rounding); the
    # angles' anchor on the branch of the sender's unwrapped first sample
    base = np.empty(5)
    for c in range(3):
        base[c] = plan[0, c]
    for c in range(3, 5):
        base[c] = y[0, c] + ((plan[0, c] - y[0, c] + np.pi) % two_pi - np.pi)
    f = _code_group(y, base, 0, 3, pfit, prefit, pbasis, plims, punit, values, 11, plan)
    _code_group(y, base, 3, 2, afit, arefit, abasis, alims, aunit, values, f, plan)
    err = 0.0
    for m in range(y.shape[0]):
        d2 = 0.0
        for c in range(3):
            d2 += (plan[m, c] - y[m, c]) ** 2
        err = max(err, np.sqrt(d2))
    return err


@njit(cache=True)
def _decode_plan(
    values: NDArray[np.int64], res: float, astep: float, pbasis: FloatArray, punit: float,
    abasis: FloatArray, aunit: float, plan: FloatArray,
) -> None:  # fmt: skip
    """The plan of a frame's fields (the encoder's reconstruction, operation for operation)."""
    _anchor_into(values, res, astep, plan)
    f = 11
    dp = pbasis.shape[1]
    for c in range(3):
        _add_column(plan, c, pbasis, values[f], values[f + 1 : f + 1 + dp], punit)
        f += 1 + dp
    da = abasis.shape[1]
    for c in range(3, 5):
        _add_column(plan, c, abasis, values[f], values[f + 1 : f + 1 + da], aunit)
        f += 1 + da


@njit(cache=True)
def _pack(values: NDArray[np.int64], widths: NDArray[np.int64], out: NDArray[np.uint8]) -> None:
    """The fields, big-endian bit after bit (two's complement), into ``out`` (zero-padded)."""
    out[:] = 0
    pos = 0
    for f in range(values.shape[0]):
        w = widths[f]
        v = values[f] & ((1 << w) - 1)
        for b in range(w - 1, -1, -1):
            if (v >> b) & 1:
                out[pos >> 3] |= np.uint8(1 << (7 - (pos & 7)))
            pos += 1


@njit(cache=True)
def _unpack(
    body: NDArray[np.uint8], widths: NDArray[np.int64], signed: NDArray[np.bool_]
) -> NDArray[np.int64]:
    """The fields of a frame body, big-endian bit after bit, two's complement if signed."""
    out = np.empty(widths.shape[0], dtype=np.int64)
    pos = 0
    for f in range(widths.shape[0]):
        v = 0
        for _ in range(widths[f]):
            v = (v << 1) | ((body[pos >> 3] >> (7 - (pos & 7))) & 1)
            pos += 1
        if signed[f] and v >= (1 << (widths[f] - 1)):
            v -= 1 << widths[f]
        out[f] = v
    return out


class _Group(NamedTuple):
    """Columns that share a coefficient layout (x, y, z; theta, psi)."""

    columns: slice
    bits: tuple[int, ...]
    unit: float
    basis: FloatArray
    """(Np, degree): T_j(s) - T_j(-1)."""
    fit: FloatArray
    """pinv(basis): the least-squares coefficients."""
    refit: FloatArray
    """Row j: the first row of pinv(basis[:, j:]), the LS value of order j given the
    orders before it."""
    lims: FloatArray
    """Largest magnitude of each order's integer."""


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
        self._groups: list[_Group] = []
        for cols, bits, unit in (
            (slice(0, 3), s.position_bits, s.position_unit),
            (slice(3, 5), s.angle_bits, s.angle_unit),
        ):
            basis = _basis(n_samples, len(bits))
            refit = np.array([np.linalg.pinv(basis[:, j:])[0] for j in range(len(bits))])
            fit = np.ascontiguousarray(np.linalg.pinv(basis), dtype=np.float64)
            lims = np.array([(1 << (b - 1)) - 1 for b in bits], dtype=np.float64)
            self._groups.append(_Group(cols, tuple(bits), unit, basis, fit, refit, lims))
        self._angle_step = 2.0 * math.pi / (1 << s.anchor_angle_bits)
        widths, signed = s.fields()
        self._widths = widths
        self._widths_array = np.array(widths, dtype=np.int64)
        self._signed = np.array(signed, dtype=np.bool_)
        self._body_bytes = -(-sum(widths) // 8)
        self.frame_bytes = s.frame_bytes
        """Length of every frame of this codec (header, payload, checksum)."""

    # -- encoding --------------------------------------------------------------------------
    def encode_decoded(
        self, sender: int, stamp: int, y_plan: FloatArray, active: bool = True
    ) -> tuple[bytes, DecodedPlan]:
        """The frame of a plan and what every receiver decodes from it (:meth:`encode`)."""
        y = np.asarray(y_plan, dtype=np.float64)
        if y.shape != (self.n_samples, 5) or not np.isfinite(y).all():
            raise ValueError(
                f"y_plan: expected a finite ({self.n_samples}, 5) array, got shape {y.shape}"
            )
        if not (0 <= sender <= MAX_SENDER or sender == SENDER_LEADER):
            raise ValueError(f"sender: expected 0..{MAX_SENDER} or {SENDER_LEADER}, got {sender}")
        if stamp < 0:
            raise ValueError(f"stamp: expected an integer >= 0, got {stamp}")
        s = self.settings
        p, g = self._groups
        values = np.zeros(len(self._widths), dtype=np.int64)
        values[:5] = (FRAME_VERSION, int(active), self.n_samples - 1, sender, stamp % STAMP_MODULUS)
        plan = np.empty((self.n_samples, 5))
        err = _encode_plan(
            y, s.anchor_resolution, float((1 << (s.anchor_bits - 1)) - 1), self._angle_step,
            1 << (s.anchor_angle_bits - 1), p.fit, p.refit, p.basis, p.lims, p.unit,
            g.fit, g.refit, g.basis, g.lims, g.unit, values, plan,
        )  # fmt: skip
        values[5] = code = bound_code(err)
        body = np.empty(self._body_bytes, dtype=np.uint8)
        _pack(values, self._widths_array, body)
        data = body.tobytes()
        frame = data + binascii.crc_hqx(data, 0xFFFF).to_bytes(2, "big")
        return frame, DecodedPlan(sender, stamp % STAMP_MODULUS, active, plan, bound_value(code))

    def encode(self, sender: int, stamp: int, y_plan: FloatArray, active: bool = True) -> bytes:
        """The frame of a plan; its bound is the exact error of :meth:`decode` on it.

        Raises
        ------
        ValueError
            For a sender outside 0..62 (or :data:`SENDER_LEADER`), a negative stamp, or a
            plan that is not (n_samples, 5) and finite.
        """
        return self.encode_decoded(sender, stamp, y_plan, active)[0]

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
        body = np.frombuffer(data, dtype=np.uint8, count=self._body_bytes)
        values = _unpack(body, self._widths_array, self._signed)
        p, g = self._groups
        plan = np.empty((self.n_samples, 5))
        _decode_plan(
            values, self.settings.anchor_resolution, self._angle_step, p.basis, p.unit,
            g.basis, g.unit, plan,
        )  # fmt: skip
        return DecodedPlan(
            int(values[3]), int(values[4]), bool(values[1]), plan, bound_value(int(values[5]))
        )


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
