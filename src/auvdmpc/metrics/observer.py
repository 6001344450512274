"""Observer metrics: settling time, error statistics after settling and chattering.

Pure NumPy functions on arrays whose first axis is time (slices of the result Dataset,
docs/results.md: ``tau_d``, ``tau_d_hat``, ``tau_d_hat_all``). ``err_norm`` is typically
``||e2(t)|| = ||tau_d_hat(t) - tau_d(t)||`` of Figure 4 of the paper, as returned by
:func:`error_norm`. Every function accepts a trailing shape (e.g. ``(time, auv)``) and
returns an array of that trailing shape, one value per column (0-d for a 1-D series).

Definitions
-----------
Settling time (:func:`settling_time`, :func:`settling_time_absolute`)
    With the samples ``(t_k, x_k)`` and a band ``b``, the settling time is ``t_j`` for the
    smallest index ``j`` such that ``x_k <= b`` for every ``k >= j``: the first sample time
    from which the series stays inside the band until the end of the record. If the last
    sample is outside the band the series never settles within the record (NaN). For
    :func:`settling_time` the band is ``band * max_k x_k`` (5 % of the peak by default);
    :func:`settling_time_absolute` takes the band in the units of ``x``. A NaN sample
    counts as outside the band.
Error statistics (:func:`error_statistics`)
    RMS and maximum of the samples with ``t_k >= t_settle`` (sample RMS: the log is
    uniformly sampled). NaN when no sample qualifies or ``t_settle`` is NaN.
Chattering (:func:`chattering`)
    Total variation per second, ``sum_k |x_{k+1} - x_k| / (t_last - t_first)``. It depends
    on the sampling (a finer log sees more variation), so compare observers on the same
    time grid only.
"""

from __future__ import annotations

import math
from typing import TypedDict

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


class ErrorStatistics(TypedDict):
    """Result of :func:`error_statistics` (arrays of the trailing shape, 0-d for 1-D input)."""

    rms: FloatArray
    """Root mean square of the error over the samples at or after ``t_settle``."""
    max: FloatArray
    """Maximum of the error over the same samples."""


def _time(t: ArrayLike) -> FloatArray:
    arr = np.asarray(t, dtype=float)
    if arr.ndim != 1 or arr.size < 2:
        raise ValueError(
            f"t: expected a 1-D time array with at least 2 samples, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or np.any(np.diff(arr) <= 0):
        raise ValueError("t: expected finite, strictly increasing sample times")
    return arr


def _series(name: str, x: ArrayLike, n: int) -> FloatArray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim < 1 or arr.shape[0] != n:
        raise ValueError(f"{name}: expected shape ({n}, ...) (time first), got shape {arr.shape}")
    return arr


def error_norm(tau_d_hat: ArrayLike, tau_d: ArrayLike) -> FloatArray:
    """``||e2|| = ||tau_d_hat - tau_d||`` over the last (DOF) axis (Figure 4 of the paper)."""
    est = np.asarray(tau_d_hat, dtype=float)
    true = np.asarray(tau_d, dtype=float)
    if est.shape != true.shape or est.ndim < 1:
        raise ValueError(
            f"tau_d_hat, tau_d: expected equal shapes (..., dof), got {est.shape} and {true.shape}"
        )
    return np.asarray(np.linalg.norm(est - true, axis=-1))


def _settle(t: FloatArray, x: FloatArray, band: FloatArray) -> FloatArray:
    outside = ~(x <= band)
    n = t.size
    # index of the last sample outside the band, per column (-1 when none)
    last_out = np.where(outside.any(axis=0), n - 1 - np.argmax(outside[::-1], axis=0), -1)
    first_in = last_out + 1
    settled = first_in < n
    return np.asarray(np.where(settled, t[np.minimum(first_in, n - 1)], np.nan), dtype=float)


def settling_time(t: ArrayLike, err_norm: ArrayLike, band: float = 0.05) -> FloatArray:
    """First time after which ``err_norm`` stays within ``band`` times its peak.

    Parameters
    ----------
    t
        Sample times, shape (n,), strictly increasing.
    err_norm
        Error magnitude (e.g. ``||e2||``), shape (n, ...) with time first.
    band
        Band as a fraction of the peak of each column over the record, in (0, 1).

    Returns
    -------
    ndarray
        The settling time (module docstring) per column, shape ``err_norm.shape[1:]``; NaN
        if the last sample is outside the band. A column identically 0 settles at ``t[0]``.
    """
    tt = _time(t)
    x = _series("err_norm", err_norm, tt.size)
    if not (math.isfinite(band) and 0.0 < band < 1.0):
        raise ValueError(f"band: expected a fraction of the peak in (0, 1), got {band}")
    return _settle(tt, x, band * np.max(x, axis=0))


def settling_time_absolute(t: ArrayLike, err_norm: ArrayLike, threshold: float) -> FloatArray:
    """First time after which ``err_norm <= threshold`` until the end (absolute band).

    Same definition as :func:`settling_time` with the band given in the units of
    ``err_norm`` (``threshold > 0``).
    """
    tt = _time(t)
    x = _series("err_norm", err_norm, tt.size)
    if not (math.isfinite(threshold) and threshold > 0.0):
        raise ValueError(f"threshold: expected a finite band > 0, got {threshold}")
    return _settle(tt, x, np.asarray(threshold))


def error_statistics(t: ArrayLike, err_norm: ArrayLike, t_settle: ArrayLike) -> ErrorStatistics:
    """RMS and maximum of ``err_norm`` over the samples with ``t >= t_settle``.

    Parameters
    ----------
    t
        Sample times, shape (n,).
    err_norm
        Error magnitude, shape (n, ...).
    t_settle
        Start of the steady-state window: a scalar or one value per trailing column
        (e.g. the result of :func:`settling_time`). NaN gives NaN statistics.

    Returns
    -------
    ErrorStatistics
        ``{"rms": ..., "max": ...}``, each of shape ``err_norm.shape[1:]``.
    """
    tt = _time(t)
    x = _series("err_norm", err_norm, tt.size)
    ts = np.asarray(t_settle, dtype=float)
    if ts.ndim > 0 and ts.shape != x.shape[1:]:
        raise ValueError(
            f"t_settle: expected a scalar or shape {x.shape[1:]} (one per column), got {ts.shape}"
        )
    mask = tt.reshape((-1,) + (1,) * (x.ndim - 1)) >= ts
    count = mask.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(np.where(mask, x * x, 0.0).sum(axis=0) / count)
    peak = np.where(mask, x, -np.inf).max(axis=0)
    rms = np.where(count > 0, rms, np.nan)
    peak = np.where(count > 0, peak, np.nan)
    return ErrorStatistics(rms=np.asarray(rms, dtype=float), max=np.asarray(peak, dtype=float))


def chattering(t: ArrayLike, signal: ArrayLike) -> FloatArray:
    """Total variation of ``signal`` per second along time (a chattering measure).

    Parameters
    ----------
    t
        Sample times, shape (n,).
    signal
        E.g. ``tau_d_hat``, shape (n, ...) with time first.

    Returns
    -------
    ndarray
        ``sum_k |signal[k+1] - signal[k]| / (t[-1] - t[0])`` per trailing column, shape
        ``signal.shape[1:]`` [signal units per second]. Depends on the sampling.
    """
    tt = _time(t)
    x = _series("signal", signal, tt.size)
    tv = np.abs(np.diff(x, axis=0)).sum(axis=0)
    return np.asarray(tv / (tt[-1] - tt[0]), dtype=float)
