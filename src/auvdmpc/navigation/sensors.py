"""Navigation sensors of one AUV: DVL, AHRS, depth sensor, USBL/LBL fixes (docs/navigation.md).

Each sensor samples the true state of eq. (1) (``eta = [x, y, z, theta, psi]``,
``nu = [u, v, w, q, r]``) at its own rate on the plant-step grid, adds white Gaussian
noise, reaches the filter ``latency`` seconds later, and loses samples at random
(``dropout_probability``) and in scheduled outage windows (a DVL losing bottom lock, a
USBL transponder out of reach). What each sensor measures:

* :class:`DvlSettings`: the body velocity (u, v, w);
* :class:`AhrsSettings`: pitch and heading (theta, psi), and the gyro rates (q, r);
* :class:`DepthSettings`: the depth z;
* :class:`FixSettings`: the position (x, y, z) from a USBL or LBL fix.

Every draw (noise, dropout) of a whole run is made up front from one seeded numpy
Generator (:func:`schedule`), so a run is reproducible and the filter reads a flat,
time-ordered table (:class:`SensorSchedule`) in compiled code. A sample's value is filled
in by the filter from the true trajectory at the sample's own time, so a delayed fix
carries the position at which it was taken (docs/decisions.md "Navigation").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Indices into the navigation state [eta, nu] (0..9) that each sensor measures.
DVL_COMPONENTS = (5, 6, 7)
AHRS_ANGLE_COMPONENTS = (3, 4)
AHRS_RATE_COMPONENTS = (8, 9)
DEPTH_COMPONENTS = (2,)
FIX_COMPONENTS = (0, 1, 2)

#: Relative tolerance when a sensor period must be a whole number of plant steps.
STEP_TOLERANCE = 1e-9


def _check_nonneg(name: str, value: float) -> float:
    val = float(value)
    if not math.isfinite(val) or val < 0:
        raise ValueError(f"{name}: expected a finite value >= 0, got {value!r}")
    return val


def _check_positive(name: str, value: float) -> float:
    val = float(value)
    if not math.isfinite(val) or val <= 0:
        raise ValueError(f"{name}: expected a finite value > 0, got {value!r}")
    return val


def _check_outages(name: str, outages: tuple[tuple[float, float], ...]) -> None:
    for window in outages:
        if len(window) != 2:
            raise ValueError(f"{name}: expected (start, end) pairs in seconds, got {window!r}")
        start, end = float(window[0]), float(window[1])
        if not (math.isfinite(start) and math.isfinite(end) and 0 <= start < end):
            raise ValueError(f"{name}: expected 0 <= start < end (finite, s), got {window!r}")


@dataclass(frozen=True)
class SensorTiming:
    """When a sensor's samples exist: rate, latency and dropouts (shared by every sensor).

    Attributes
    ----------
    rate
        Samples per second [Hz], > 0; ``1 / rate`` must be a whole number of plant steps.
    latency
        Delay [s] from the sample's instant to its arrival at the filter, >= 0 (rounded
        to the nearest plant step).
    dropout_probability
        Probability in [0, 1) that a sample is lost (independently per sample and AUV).
    outages
        ``(start, end)`` windows [s] in which every sample taken is lost (all AUVs).
    """

    rate: float
    latency: float = 0.0
    dropout_probability: float = 0.0
    outages: tuple[tuple[float, float], ...] = ()

    def _validate_timing(self, prefix: str) -> None:
        _check_positive(f"{prefix}.rate", self.rate)
        _check_nonneg(f"{prefix}.latency", self.latency)
        p = float(self.dropout_probability)
        if not 0.0 <= p < 1.0:
            raise ValueError(
                f"{prefix}.dropout_probability: expected a value in [0, 1), "
                f"got {self.dropout_probability!r}"
            )
        _check_outages(f"{prefix}.outages", self.outages)

    def steps(self, prefix: str, dt: float) -> tuple[int, int]:
        """(sample period, latency) in plant steps of ``dt`` seconds."""
        period = 1.0 / (self.rate * dt)
        n = round(period)
        if n < 1 or abs(period - n) > STEP_TOLERANCE * max(period, 1.0):
            raise ValueError(
                f"{prefix}.rate: expected 1/rate to be a whole number of plant steps of "
                f"{dt:g} s, got {self.rate!r} Hz"
            )
        return n, round(self.latency / dt)


@dataclass(frozen=True)
class DvlSettings(SensorTiming):
    """Doppler velocity log: body velocity (u, v, w) with noise ``sigma`` [m/s]."""

    rate: float = 5.0
    sigma: float = 0.01

    def __post_init__(self) -> None:
        self._validate_timing("navigation.dvl")
        _check_nonneg("navigation.dvl.sigma", self.sigma)


@dataclass(frozen=True)
class AhrsSettings(SensorTiming):
    """Attitude and heading reference: theta, psi (``sigma`` [rad]) and q, r (``rate_sigma``)."""

    rate: float = 20.0
    sigma: float = math.radians(0.5)
    rate_sigma: float = 1e-3

    def __post_init__(self) -> None:
        self._validate_timing("navigation.ahrs")
        _check_nonneg("navigation.ahrs.sigma", self.sigma)
        _check_nonneg("navigation.ahrs.rate_sigma", self.rate_sigma)


@dataclass(frozen=True)
class DepthSettings(SensorTiming):
    """Pressure depth sensor: z with noise ``sigma`` [m]."""

    rate: float = 5.0
    sigma: float = 0.05

    def __post_init__(self) -> None:
        self._validate_timing("navigation.depth")
        _check_nonneg("navigation.depth.sigma", self.sigma)


@dataclass(frozen=True)
class FixSettings(SensorTiming):
    """USBL or LBL position fix: (x, y, z) with noise ``sigma`` [m], delayed by ``latency``.

    ``latency`` must not exceed the sample period: the filter holds one delayed fix at a
    time (docs/decisions.md "Navigation").
    """

    rate: float = 1.0
    sigma: float = 0.5
    latency: float = 0.5

    def __post_init__(self) -> None:
        self._validate_timing("navigation.fix")
        _check_nonneg("navigation.fix.sigma", self.sigma)
        if self.latency > 1.0 / self.rate * (1.0 + STEP_TOLERANCE):
            raise ValueError(
                f"navigation.fix.latency: expected at most the fix period 1/rate = "
                f"{1.0 / self.rate:g} s, got {self.latency!r}"
            )


@dataclass(frozen=True)
class SensorSuite:
    """The sensors of every AUV (None: that sensor is absent)."""

    dvl: DvlSettings | None = DvlSettings()
    ahrs: AhrsSettings | None = AhrsSettings()
    depth: DepthSettings | None = DepthSettings()
    fix: FixSettings | None = FixSettings()


class SensorSchedule(NamedTuple):
    """Every sample of a run for a fleet, ordered by (AUV, arrival step, taken step).

    One row per measured scalar. ``component`` is the index into [eta, nu] that is
    measured; ``delayed`` marks the rows of a fix that reaches the filter later than it
    was taken (the filter clones the position when it is taken). ``value`` is filled by
    the filter at the sample's step from the true trajectory plus ``noise``.
    """

    auv_ptr: IntArray
    """Rows of AUV i are ``auv_ptr[i]:auv_ptr[i + 1]`` (length N + 1)."""
    taken: IntArray
    """Plant step at which the sample is taken (global step index, >= 1)."""
    arrival: IntArray
    """Plant step at which it reaches the filter (>= taken)."""
    component: IntArray
    noise: FloatArray
    variance: FloatArray
    """Measurement noise variance (the filter's R)."""
    angle: NDArray[np.bool_]
    """Whether the innovation is an angle (wrapped to (-pi, pi])."""
    delayed: NDArray[np.bool_]
    value: FloatArray
    by_taken: IntArray
    """The rows ordered by (AUV, taken step) (same ``auv_ptr``)."""


def _sensor_rows(
    components: tuple[int, ...],
    sigmas: tuple[float, ...],
    timing: SensorTiming,
    prefix: str,
    n_auv: int,
    n_steps: int,
    dt: float,
    rng: np.random.Generator,
) -> dict[str, NDArray[np.generic]]:
    """The rows of one sensor for the whole fleet and run (noise and dropouts drawn)."""
    period, latency = timing.steps(prefix, dt)
    taken = np.arange(period, n_steps + 1, period, dtype=np.int64)
    n_s, n_c = taken.size, len(components)
    noise = rng.standard_normal((n_auv, n_s, n_c)) * np.asarray(sigmas)
    kept = rng.random((n_auv, n_s)) >= timing.dropout_probability
    t = taken * dt
    for start, end in timing.outages:
        kept &= ~((t >= start) & (t < end))[None, :]
    auv = np.repeat(np.arange(n_auv), n_s * n_c).reshape(n_auv, n_s, n_c)
    mask = np.repeat(kept[:, :, None], n_c, axis=2)
    comp = np.broadcast_to(np.asarray(components, dtype=np.int64), (n_auv, n_s, n_c))
    var = np.broadcast_to(np.square(np.asarray(sigmas, dtype=float)), (n_auv, n_s, n_c))
    tk = np.broadcast_to(taken[None, :, None], (n_auv, n_s, n_c))
    return {
        "auv": auv[mask],
        "taken": tk[mask],
        "arrival": tk[mask] + latency,
        "component": comp[mask],
        "noise": noise[mask],
        "variance": var[mask],
        "angle": np.isin(comp[mask], AHRS_ANGLE_COMPONENTS),
        "delayed": np.full(int(mask.sum()), latency > 0),
    }


def sample_step(suite: SensorSuite, dt: float) -> int:
    """The largest number of plant steps dividing every sample and arrival step (0: none).

    The gcd of the present sensors' periods and latencies in plant steps: a filter whose
    covariance moves every such number of steps has it current at every sample.
    """
    steps = [
        n
        for name, block in (
            ("dvl", suite.dvl), ("ahrs", suite.ahrs), ("depth", suite.depth), ("fix", suite.fix)
        )
        if block is not None
        for n in block.steps(f"navigation.{name}", dt)
    ]  # fmt: skip
    return math.gcd(*steps) if steps else 0


def schedule(
    suite: SensorSuite, n_auv: int, n_steps: int, dt: float, rng: np.random.Generator
) -> SensorSchedule:
    """Draw every sample of ``n_steps`` plant steps of ``dt`` seconds for ``n_auv`` AUVs.

    Samples are taken at multiples of each sensor's period (never at step 0, where the
    filter starts from its prior). The draws come from ``rng`` sensor by sensor, in the
    order DVL, AHRS, depth, fix.
    """
    if n_auv < 1:
        raise ValueError(f"n_auv: expected >= 1, got {n_auv!r}")
    if n_steps < 0:
        raise ValueError(f"n_steps: expected >= 0, got {n_steps!r}")
    _check_positive("dt", dt)
    parts: list[dict[str, NDArray[np.generic]]] = []
    if suite.dvl is not None:
        s = suite.dvl.sigma
        parts.append(
            _sensor_rows(
                DVL_COMPONENTS, (s, s, s), suite.dvl, "navigation.dvl", n_auv, n_steps, dt, rng
            )
        )
    if suite.ahrs is not None:
        a, g = suite.ahrs.sigma, suite.ahrs.rate_sigma
        parts.append(
            _sensor_rows(
                AHRS_ANGLE_COMPONENTS + AHRS_RATE_COMPONENTS, (a, a, g, g), suite.ahrs,
                "navigation.ahrs", n_auv, n_steps, dt, rng,
            )
        )  # fmt: skip
    if suite.depth is not None:
        parts.append(
            _sensor_rows(
                DEPTH_COMPONENTS, (suite.depth.sigma,), suite.depth, "navigation.depth", n_auv,
                n_steps, dt, rng,
            )
        )  # fmt: skip
    if suite.fix is not None:
        s = suite.fix.sigma
        parts.append(
            _sensor_rows(
                FIX_COMPONENTS, (s, s, s), suite.fix, "navigation.fix", n_auv, n_steps, dt, rng
            )
        )
    keys = ("auv", "taken", "arrival", "component", "noise", "variance", "angle", "delayed")
    cols = {
        k: np.concatenate([p[k] for p in parts]) if parts else np.zeros(0, dtype=np.int64)
        for k in keys
    }
    order = np.lexsort((cols["taken"], cols["arrival"], cols["auv"]))
    auv = np.asarray(cols["auv"], dtype=np.int64)[order]
    ptr = np.searchsorted(auv, np.arange(n_auv + 1)).astype(np.int64)
    taken_sorted = np.asarray(cols["taken"], dtype=np.int64)[order]
    return SensorSchedule(
        auv_ptr=ptr,
        taken=taken_sorted,
        arrival=np.ascontiguousarray(cols["arrival"][order], dtype=np.int64),
        component=np.ascontiguousarray(cols["component"][order], dtype=np.int64),
        noise=np.ascontiguousarray(cols["noise"][order], dtype=np.float64),
        variance=np.ascontiguousarray(cols["variance"][order], dtype=np.float64),
        angle=np.ascontiguousarray(cols["angle"][order], dtype=np.bool_),
        delayed=np.ascontiguousarray(cols["delayed"][order], dtype=np.bool_),
        value=np.full(order.size, np.nan),
        by_taken=np.lexsort((np.arange(order.size), taken_sorted, auv)).astype(np.int64),
    )


__all__ = [
    "AhrsSettings",
    "DepthSettings",
    "DvlSettings",
    "FixSettings",
    "SensorSchedule",
    "SensorSuite",
    "SensorTiming",
    "sample_step",
    "schedule",
]
