"""The wire format of a fleet run (docs/protocol.md): key expressions and payloads.

Two kinds of payload travel:

* **Exchange frames** (``<fleet>/auv<i>/input`` world -> agent, ``<fleet>/auv<i>/output``
  agent -> world): what the closed loop needs, lossless (little-endian float64 arrays
  behind a small header), so that a lockstep fleet reproduces the in-process run bit for
  bit. A frame is a :class:`Frame`: header (magic, version, kind, vehicle, period, send
  time) and :class:`Record` s (measurement, observer samples, plans, force, ...).
* **ROS 2 topics** (``<fleet>/auv<i>/state``, ``.../wrench``, ``.../plan``,
  ``<fleet>/world/clock``): standard ROS 2 messages in CDR (rosbags' type store), for a
  ROS 2 system behind zenoh-bridge-ros2dds or rmw_zenoh and for bags
  (:mod:`auvdmpc.fleet.bag`).

The 5-DOF mapping (eta = [x, y, z, theta, psi] in the NED earth frame, nu = [u, v, w, q,
r] and tau = [X, Y, Z, M, N] in the body frame, docs/decisions.md "Vehicle"): positions
and linear velocities map to their ROS fields; the attitude is the quaternion of roll 0,
pitch theta, yaw psi (ZYX); q, r are twist.angular.y, .z (angular.x, the roll rate, is 0);
M, N are torque.y, .z. Frame names carry the protocol version: the earth frame is
``auvdmpc/1``, AUV i's body frame ``auvdmpc/1/auv<i>``.

Every decoder returns None for a payload it refuses (garbage, truncated, oversized, wrong
version, wrong sender, non-finite) and counts the reason in a :class:`DropCounter`; none
raises.
"""

from __future__ import annotations

import math
import struct
from collections import Counter
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag, StrEnum
from functools import cache
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Protocol name and version; the frame names of the ROS messages start with it.
PROTOCOL = "auvdmpc/1"
#: Version of the exchange frames (2: the SCHEDULE and APPLIED records; 3: the STATS
#: record's QP status codes).
VERSION = 3
MAGIC = b"AUVD"
#: Largest payload accepted on any key [bytes] (a 64-AUV input frame is ~60 kB).
MAX_PAYLOAD = 1 << 20
#: Largest array in a record (rows x cols).
MAX_ROWS = 4096
MAX_COLS = 64
#: Sender index of the virtual leader (auvdmpc.network.LEADER).
LEADER_SENDER = -1


class FrameKind(IntEnum):
    """Direction of an exchange frame."""

    INPUT = 1
    """World -> agent: what vehicle i measures and hears at period k."""
    OUTPUT = 2
    """Agent -> world: the force, plan and logs vehicle i computed for period k."""


class FrameFlag(IntFlag):
    """Header flags of an exchange frame."""

    NONE = 0
    FINAL = 1
    """Input after the last period: run the observer over it, no controller step."""


class RecordType(IntEnum):
    """What a record of an exchange frame holds (rows x cols float64)."""

    MEASUREMENT = 1
    """1 x 10: measured eta, nu at period k (input)."""
    SAMPLES = 2
    """n_sub x 10: pose and observer velocity at each plant step of period ``stamp``
    (input: what the observers run on)."""
    PLAN = 3
    """Np x 5: a plan y(s+1..s+Np) of ``sender`` computed at period ``stamp`` = s."""
    FORCE = 4
    """1 x 5: commanded tau (output)."""
    VELOCITY = 5
    """1 x 5: v_cmd of the outer loop (output; absent in scheme c or when stopped)."""
    STATS = 6
    """1 x len(STATS_FIELDS): solver statistics and timing (output)."""
    ESTIMATES = 7
    """(n_observers * rows) x 5: observer estimates at the logged plant steps of period
    ``stamp`` (output)."""
    STALE = 8
    """1 x n: indices of the graph neighbours whose plans were stale (output)."""
    INITIAL = 9
    """1 x 10: the measured eta, nu the observers start from (input of period 0)."""
    MARGIN = 10
    """1 x 1: the vehicle's own position bound [m] for its collision rows (input, with
    navigation on: docs/navigation.md "Collision margins")."""
    BOUNDS = 11
    """1 x n: the declared position bounds [m] (``auvdmpc.network.Message.position_bound``)
    of the frame's n PLAN records, in their order (input; absent: every bound is 0). The
    robust collision rows widen by them (docs/safety.md)."""
    CODED = 12
    """A plan as the compact frame of :mod:`auvdmpc.comm.codec` (the acoustic channel, or
    ``comm.encode``): 1 x n BYTES (``Record.raw``, not float64) of ``sender``'s plan of
    period ``stamp``, flags as a PLAN record's (input: the frame the receiver decoded;
    output: the frame the agent's modem sends)."""
    COMMITMENTS = 13
    """n x len(COMMITMENT_FIELDS): per NEAR plan record of the frame, in their order, what
    the receiver knows of its sender's broadcast commitment (``auvdmpc.network.Commitment``,
    docs/safety.md "Broadcast commitment"; input; absent: none is known)."""
    LINKS = 14
    """m x 1: the links (ages [periods]) of the COMMITMENTS rows, concatenated in their
    order (input; absent: no row has a link)."""
    BROADCAST = 15
    """(1 + Np) x 5: the vehicle's own last broadcast as its receivers decoded it (stamp:
    its period), row 0 its box [delta_B [m], growth per lead [m], hold [periods], reserve
    [m], flat leads] (``auvdmpc.network.BroadcastBox``), rows 1.. the plan (input, with a broadcast
    commitment: ``PlanExchange.broadcast_reference``)."""
    SCHEDULE = 16
    """(Np - 1) x 5: the planned forces tau(k+1..k+Np-1|k) of the step's inner (or single)
    loop (output): what the world applies in the periods the agent then misses
    (docs/protocol.md "Deadline misses")."""
    APPLIED = 17
    """1 x 5: the force the world commanded to the vehicle in period k-1 (its answer's, or
    the schedule's after a miss), stamp the last period whose answer it used (-1: none;
    input of periods k >= 1 and of the FINAL frame)."""


#: Record types whose payload is bytes (``Record.raw``): 1 row of ``cols`` bytes.
BYTE_RECORDS = frozenset({RecordType.CODED})
#: Longest byte record [bytes] (a codec frame is 32-36 bytes).
MAX_RAW = 256


class RecordFlag(IntFlag):
    """Flags of a PLAN record: how the receiver uses it."""

    NONE = 0
    ACTIVE = 1
    """The sender's actuators work (auvdmpc.network.Message.active)."""
    NEIGHBOUR = 2
    """A graph neighbour's plan (the inbox, eq. (30))."""
    NEAR = 4
    """A proximity candidate's plan (collision avoidance, (26)-(28))."""
    LEADER = 8
    """The virtual leader's plan."""


#: Columns of the STATS record.
STATS_FIELDS = (
    "outer_present",
    "outer_time",
    "outer_iterations",
    "outer_qp_status",
    "outer_active_set",
    "inner_present",
    "inner_time",
    "inner_iterations",
    "inner_qp_status",
    "inner_active_set",
    "slack",
    "compute_time",
    "n_ca_rows",
    "plan_age",
    "leader_age",
    "cpu_time",
    "input_latency",
    "safety_action",
    "tube_error",
    "position_bound",
    "broadcast_breach",
)
#: Columns of the COMMITMENTS record: the sender of the plan it belongs to, whether a
#: commitment is known (1) or not (0: every other column 0), ``Commitment``'s width, delta,
#: growth and in_box (0/1), and how many of the LINKS rows are its links.
COMMITMENT_FIELDS = ("sender", "known", "width", "delta", "growth", "in_box", "links", "flat")

#: ``tube_error`` on the wire when there is none (NaN never crosses: non-finite frames are
#: dropped); decoded back to NaN.
NO_TUBE_ERROR = -1.0
#: ``broadcast_breach`` (>= 0) on the wire when there is no commitment; decoded to NaN.
NO_BREACH = -1.0

_HEADER = struct.Struct("<4sHBBHHiq")  # magic, version, kind, flags, vehicle, records, k, ns
_RECORD = struct.Struct("<BBhiHH")  # type, flags, sender, stamp, rows, cols


class DropReason(StrEnum):
    """Why a payload was dropped."""

    GARBAGE = "garbage"
    TRUNCATED = "truncated"
    OVERSIZED = "oversized"
    VERSION = "version"
    SENDER = "sender"
    NON_FINITE = "non_finite"


@dataclass
class DropCounter:
    """Payloads dropped per key kind and reason (reported in metrics.json)."""

    counts: Counter[str] = field(default_factory=Counter)

    def drop(self, what: str, reason: DropReason) -> None:
        self.counts[f"{what}:{reason.value}"] += 1

    @property
    def total(self) -> int:
        return sum(self.counts.values())


class Record(NamedTuple):
    """One array of an exchange frame."""

    type: RecordType
    data: FloatArray
    sender: int = 0
    stamp: int = 0
    flags: RecordFlag = RecordFlag.NONE
    raw: bytes = b""
    """The bytes of a :data:`BYTE_RECORDS` record (its ``data`` is then empty)."""


#: ``data`` of a byte record.
NO_DATA: FloatArray = np.zeros((1, 0))


class Frame(NamedTuple):
    """An exchange frame (see the module docstring)."""

    kind: FrameKind
    vehicle: int
    """0-based vehicle index the frame is for (input) or from (output)."""
    period: int
    records: tuple[Record, ...]
    sent_ns: int = 0
    """Sender's time.monotonic_ns() when sent (latency; one machine)."""
    flags: FrameFlag = FrameFlag.NONE


# -- keys ------------------------------------------------------------------------------------
def vehicle_key(fleet: str, index: int, topic: str) -> str:
    """``<fleet>/auv<i>/<topic>`` for 0-based ``index`` (AUV number i = index + 1)."""
    return f"{fleet}/auv{index + 1}/{topic}"


def world_key(fleet: str, topic: str) -> str:
    """``<fleet>/world/<topic>``."""
    return f"{fleet}/world/{topic}"


def validate_fleet_name(name: str) -> str:
    """A fleet name usable as the first chunk of a key expression.

    Raises
    ------
    ValueError
        For an empty name or one with characters other than letters, digits, ``_``, ``-``.
    """
    if not name or not all(c.isascii() and (c.isalnum() or c in "_-") for c in name):
        raise ValueError(f"fleet: expected a name of letters, digits, '_' or '-', got {name!r}")
    return name


# -- exchange frames -------------------------------------------------------------------------
def encode_frame(frame: Frame) -> bytes:
    """The bytes of ``frame`` (header, then each record's header and float64 data)."""
    parts = [
        _HEADER.pack(
            MAGIC, VERSION, int(frame.kind), int(frame.flags), frame.vehicle,
            len(frame.records), frame.period, frame.sent_ns,
        )
    ]  # fmt: skip
    for rec in frame.records:
        if rec.type in BYTE_RECORDS:
            head = (int(rec.type), int(rec.flags), rec.sender, rec.stamp, 1, len(rec.raw))
            parts += [_RECORD.pack(*head), bytes(rec.raw)]
            continue
        data = np.ascontiguousarray(rec.data, dtype="<f8")
        if data.ndim == 1:
            data = data.reshape(1, -1)
        rows, cols = data.shape
        parts.append(_RECORD.pack(int(rec.type), int(rec.flags), rec.sender, rec.stamp, rows, cols))
        parts.append(data.tobytes())
    return b"".join(parts)


def decode_frame(payload: bytes, kind: FrameKind, vehicle: int, drops: DropCounter) -> Frame | None:
    """The frame in ``payload`` if it is a valid ``kind`` frame of ``vehicle``, else None.

    Checks size, magic, version, kind, vehicle, every record's type and shape, that the
    records fill the payload exactly and that every value is finite.
    """
    what = kind.name.lower()
    if len(payload) > MAX_PAYLOAD:
        drops.drop(what, DropReason.OVERSIZED)
        return None
    if len(payload) < _HEADER.size:
        drops.drop(what, DropReason.TRUNCATED)
        return None
    magic, version, raw_kind, raw_flags, veh, n_rec, period, sent = _HEADER.unpack_from(payload)
    if magic != MAGIC or raw_kind not in FrameKind._value2member_map_:
        drops.drop(what, DropReason.GARBAGE)
        return None
    if version != VERSION:
        drops.drop(what, DropReason.VERSION)
        return None
    if raw_kind != kind or veh != vehicle:
        drops.drop(what, DropReason.SENDER)
        return None
    if raw_flags & ~int(FrameFlag.FINAL):
        drops.drop(what, DropReason.GARBAGE)
        return None
    records = _decode_records(payload, _HEADER.size, n_rec)
    if isinstance(records, DropReason):
        drops.drop(what, records)
        return None
    return Frame(FrameKind(raw_kind), veh, period, records, sent, FrameFlag(raw_flags))


def _decode_records(payload: bytes, offset: int, count: int) -> tuple[Record, ...] | DropReason:
    records: list[Record] = []
    for _ in range(count):
        if offset + _RECORD.size > len(payload):
            return DropReason.TRUNCATED
        rtype, flags, sender, stamp, rows, cols = _RECORD.unpack_from(payload, offset)
        offset += _RECORD.size
        if rtype not in RecordType._value2member_map_ or flags & ~0xF:
            return DropReason.GARBAGE
        if rtype in BYTE_RECORDS:
            if rows != 1 or not 1 <= cols <= MAX_RAW:
                return DropReason.GARBAGE
            if offset + cols > len(payload):
                return DropReason.TRUNCATED
            raw = payload[offset : offset + cols]
            offset += cols
            records.append(
                Record(RecordType(rtype), NO_DATA, sender, stamp, RecordFlag(flags), bytes(raw))
            )
            continue
        if not (1 <= rows <= MAX_ROWS and 0 <= cols <= MAX_COLS):
            return DropReason.GARBAGE
        n_bytes = rows * cols * 8
        if offset + n_bytes > len(payload):
            return DropReason.TRUNCATED
        data = np.frombuffer(payload, dtype="<f8", count=rows * cols, offset=offset)
        offset += n_bytes
        if not np.isfinite(data).all():
            return DropReason.NON_FINITE
        records.append(
            Record(
                RecordType(rtype),
                data.astype(np.float64).reshape(rows, cols),
                sender,
                stamp,
                RecordFlag(flags),
            )
        )
    if offset != len(payload):
        return DropReason.GARBAGE
    return tuple(records)


# -- ROS 2 messages (CDR through rosbags' type store) ----------------------------------------
@cache
def typestore() -> Any:
    """rosbags' type store of ROS 2 Humble (the message definitions every distro shares)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


ODOMETRY = "nav_msgs/msg/Odometry"
WRENCH = "geometry_msgs/msg/WrenchStamped"
PATH = "nav_msgs/msg/Path"
CLOCK = "rosgraph_msgs/msg/Clock"


def earth_frame() -> str:
    """Name of the NED earth frame (the protocol version)."""
    return PROTOCOL


def body_frame(index: int) -> str:
    """Name of AUV ``index``'s body frame (0-based index, AUV number index + 1)."""
    return f"{PROTOCOL}/auv{index + 1}"


def quaternion(theta: float, psi: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of roll 0, pitch ``theta``, yaw ``psi`` (ZYX Euler angles)."""
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cp, sp = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (-st * sp, st * cp, ct * sp, ct * cp)


def pitch_yaw(x: float, y: float, z: float, w: float) -> tuple[float, float]:
    """(theta, psi) of a quaternion (ZYX Euler angles; the roll is dropped)."""
    s = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    return math.asin(s), math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _time(t: float) -> Any:
    types = typestore().types
    ns = round(t * 1e9)
    return types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _seconds(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def _header(t: float, frame_id: str) -> Any:
    return typestore().types["std_msgs/msg/Header"](stamp=_time(t), frame_id=frame_id)


def _pose(eta: FloatArray) -> Any:
    types = typestore().types
    qx, qy, qz, qw = quaternion(float(eta[3]), float(eta[4]))
    return types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](
            x=float(eta[0]), y=float(eta[1]), z=float(eta[2])
        ),
        orientation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
    )


def _vector(x: float, y: float, z: float) -> Any:
    return typestore().types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def encode_state(index: int, t: float, eta: FloatArray, nu: FloatArray) -> bytes:
    """nav_msgs/Odometry of AUV ``index``'s measured eta, nu at time ``t``."""
    types = typestore().types
    cov = np.zeros(36)
    msg = types[ODOMETRY](
        header=_header(t, earth_frame()),
        child_frame_id=body_frame(index),
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(eta), covariance=cov),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](
            twist=types["geometry_msgs/msg/Twist"](
                linear=_vector(float(nu[0]), float(nu[1]), float(nu[2])),
                angular=_vector(0.0, float(nu[3]), float(nu[4])),
            ),
            covariance=cov,
        ),
    )
    return bytes(typestore().serialize_cdr(msg, ODOMETRY))


def encode_wrench(index: int, t: float, tau: FloatArray) -> bytes:
    """geometry_msgs/WrenchStamped of AUV ``index``'s tau at time ``t`` (body frame)."""
    types = typestore().types
    msg = types[WRENCH](
        header=_header(t, body_frame(index)),
        wrench=types["geometry_msgs/msg/Wrench"](
            force=_vector(float(tau[0]), float(tau[1]), float(tau[2])),
            torque=_vector(0.0, float(tau[3]), float(tau[4])),
        ),
    )
    return bytes(typestore().serialize_cdr(msg, WRENCH))


def encode_plan(index: int, t: float, period: float, y_plan: FloatArray) -> bytes:
    """nav_msgs/Path of AUV ``index``'s plan computed at time ``t``: y(t + m period)."""
    types = typestore().types
    poses = [
        types["geometry_msgs/msg/PoseStamped"](
            header=_header(t + (m + 1) * period, body_frame(index)), pose=_pose(y)
        )
        for m, y in enumerate(np.asarray(y_plan))
    ]
    msg = types[PATH](header=_header(t, earth_frame()), poses=poses)
    return bytes(typestore().serialize_cdr(msg, PATH))


def encode_clock(t: float) -> bytes:
    """rosgraph_msgs/Clock of simulated time ``t``."""
    msg = typestore().types[CLOCK](clock=_time(t))
    return bytes(typestore().serialize_cdr(msg, CLOCK))


def _deserialize(payload: bytes, msgtype: str, what: str, drops: DropCounter) -> Any | None:
    if len(payload) > MAX_PAYLOAD:
        drops.drop(what, DropReason.OVERSIZED)
        return None
    try:
        return typestore().deserialize_cdr(payload, msgtype)
    except Exception:  # rosbags raises several kinds for malformed CDR: all are a bad payload
        drops.drop(what, DropReason.GARBAGE)
        return None


def _finite(values: list[float], what: str, drops: DropCounter) -> bool:
    if all(math.isfinite(v) for v in values):
        return True
    drops.drop(what, DropReason.NON_FINITE)
    return False


def _check_frames(
    got: tuple[str, ...], want: tuple[str, ...], what: str, drops: DropCounter
) -> bool:
    if got == want:
        return True
    version_ok = all(g.split("/")[:2] == PROTOCOL.split("/") for g in got)
    drops.drop(what, DropReason.SENDER if version_ok else DropReason.VERSION)
    return False


def _eta_of(pose: Any) -> list[float]:
    p, q = pose.position, pose.orientation
    theta, psi = pitch_yaw(q.x, q.y, q.z, q.w)
    return [p.x, p.y, p.z, theta, psi]


class State(NamedTuple):
    t: float
    eta: FloatArray
    nu: FloatArray


def decode_state(payload: bytes, index: int, drops: DropCounter) -> State | None:
    """(t, eta, nu) of an Odometry from AUV ``index`` (None if refused)."""
    msg = _deserialize(payload, ODOMETRY, "state", drops)
    if msg is None or not _check_frames(
        (msg.header.frame_id, msg.child_frame_id),
        (earth_frame(), body_frame(index)),
        "state",
        drops,
    ):
        return None
    tw = msg.twist.twist
    q = msg.pose.pose.orientation
    eta = _eta_of(msg.pose.pose) if _finite([q.x, q.y, q.z, q.w], "state", drops) else None
    if eta is None:
        return None
    nu = [tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.y, tw.angular.z]
    if not _finite([*eta, *nu], "state", drops):
        return None
    return State(_seconds(msg.header.stamp), np.array(eta), np.array(nu))


class Wrench(NamedTuple):
    t: float
    tau: FloatArray


def decode_wrench(payload: bytes, index: int, drops: DropCounter) -> Wrench | None:
    """(t, tau) of a WrenchStamped from AUV ``index`` (None if refused)."""
    msg = _deserialize(payload, WRENCH, "wrench", drops)
    if msg is None or not _check_frames(
        (msg.header.frame_id,), (body_frame(index),), "wrench", drops
    ):
        return None
    f, m = msg.wrench.force, msg.wrench.torque
    tau = [f.x, f.y, f.z, m.y, m.z]
    if not _finite(tau, "wrench", drops):
        return None
    return Wrench(_seconds(msg.header.stamp), np.array(tau))


class Plan(NamedTuple):
    t: float
    times: FloatArray
    y_plan: FloatArray


def decode_plan(payload: bytes, index: int, drops: DropCounter) -> Plan | None:
    """(t, sample times, y_plan) of a Path from AUV ``index`` (None if refused)."""
    msg = _deserialize(payload, PATH, "plan", drops)
    if msg is None:
        return None
    frames = (msg.header.frame_id, *(p.header.frame_id for p in msg.poses))
    if not msg.poses or not _check_frames(
        frames, (earth_frame(), *[body_frame(index)] * len(msg.poses)), "plan", drops
    ):
        if not msg.poses:
            drops.drop("plan", DropReason.TRUNCATED)
        return None
    y = [_eta_of(p.pose) for p in msg.poses]
    if not _finite([v for row in y for v in row], "plan", drops):
        return None
    times = np.array([_seconds(p.header.stamp) for p in msg.poses])
    return Plan(_seconds(msg.header.stamp), times, np.array(y))


def decode_clock(payload: bytes, drops: DropCounter) -> float | None:
    """Simulated time of a Clock message (None if refused; the type has no version field)."""
    msg = _deserialize(payload, CLOCK, "clock", drops)
    return None if msg is None else _seconds(msg.clock)
