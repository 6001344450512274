"""Run metrics, computed from the result Dataset alone (definitions in docs/metrics.md)."""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from auvdmpc.log_codes import A4_BREACHES, BRAKING_ACTIONS, QpStatus, SafetyAction
from auvdmpc.metrics.comm import comm_metrics
from auvdmpc.metrics.navigation import navigation_metrics
from auvdmpc.metrics.observer import (
    chattering,
    error_statistics,
    settling_time,
    settling_time_absolute,
)
from auvdmpc.scheme import Scheme

#: Default position-error threshold of ``settling_time_s`` [m] (docs/decisions.md "Metrics").
SETTLING_THRESHOLD_M = 0.5


def _commands_velocity(scheme: str) -> bool:
    """Whether ``v_cmd`` is an outer loop's command bounded by (24) (a dual-loop scheme, or a
    result that does not say its scheme); scheme (c) bounds the realised velocity softly."""
    try:
        return Scheme(scheme).dual_loop
    except ValueError:
        return True


def position_errors(ds: xr.Dataset) -> NDArray[np.float64]:
    """||p_i(t) - (p_r(t) + r_if)|| per logged sample and vehicle, shape (time, auv)."""
    diff = ds["eta"].values[..., :3] - ds["eta_des"].values[..., :3]
    return np.asarray(np.linalg.norm(diff, axis=-1))


def pair_distances(ds: xr.Dataset) -> tuple[NDArray[np.float64], list[tuple[int, int]]]:
    """Distance of every pair (i < j) per logged sample, shape (time, n_pairs), and the pairs."""
    pos = ds["eta"].values[..., :3]
    n = pos.shape[1]
    ii, jj = np.triu_indices(n, k=1)
    d = np.linalg.norm(pos[:, ii] - pos[:, jj], axis=-1)
    pairs = [(int(a) + 1, int(b) + 1) for a, b in zip(ii, jj, strict=True)]
    return np.asarray(d), pairs


def settling_time_below(
    t: NDArray[np.float64], err: NDArray[np.float64], threshold: float
) -> float:
    """First time after which every column of ``err`` stays below ``threshold`` (NaN if never)."""
    worst = err.max(axis=1) if err.ndim == 2 else err
    above = np.flatnonzero(worst >= threshold)
    if above.size == 0:
        return float(t[0])
    last = above[-1]
    if last + 1 >= t.size:
        return float("nan")
    return float(t[last + 1])


def _bound_violation(
    x: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64]
) -> float:
    finite = np.isfinite(x)
    if not finite.any():
        return 0.0
    excess = np.maximum(x - hi, lo - x)
    return float(max(0.0, np.nanmax(np.where(finite, excess, -np.inf))))


def compute_metrics(
    ds: xr.Dataset, *, settling_threshold: float = SETTLING_THRESHOLD_M
) -> dict[str, Any]:
    """Every metric of docs/metrics.md for one run.

    Parameters
    ----------
    ds
        A result Dataset (docs/results.md).
    settling_threshold
        Position-error threshold of ``settling_time_s`` [m].
    """
    t = ds["time"].values
    attrs = ds.attrs
    n_auv = int(ds.sizes["auv"])
    err = position_errors(ds)
    half = t >= (t[0] + t[-1]) / 2.0 if t.size else np.zeros(0, dtype=bool)
    dist, _pairs = pair_distances(ds)
    r_s = float(attrs.get("r_s", np.nan))
    dt_log = float(t[1] - t[0]) if t.size > 1 else 0.0
    min_dist_t = dist.min(axis=1) if dist.size else np.full(t.size, np.inf)

    tau = ds["tau"].values
    tau_lo = np.asarray(attrs["tau_min"], dtype=float)
    tau_hi = np.asarray(attrs["tau_max"], dtype=float)
    u_lo = np.asarray(attrs["u_v_min"], dtype=float)
    u_hi = np.asarray(attrs["u_v_max"], dtype=float)
    v_cmd = ds["v_cmd"].values
    nu = ds["nu"].values
    status = ds["qp_status"].values
    ran = status != QpStatus.NOT_RUN
    qp_time = ds["qp_time"].values[ran]
    ctrl = ds["controller_time"].values
    scheme = str(attrs.get("scheme", ""))
    commanded = v_cmd if _commands_velocity(scheme) else nu

    m: dict[str, Any] = {
        "scheme": scheme,
        "n_auv": n_auv,
        "complete": bool(attrs.get("complete", 1)),
        "reason": str(attrs.get("reason", "")),
        "duration_s": float(attrs.get("simulated_time", t[-1] if t.size else 0.0)),
        "requested_duration_s": float(attrs.get("requested_duration", np.nan)),
        "wall_time_s": float(attrs.get("wall_time", np.nan)),
        "controller_time_s": float(np.nansum(ctrl)),
        "plant_time_s": float(attrs.get("plant_time", np.nan)),
        "observer_time_s": float(attrs.get("observer_time", np.nan)),
        "logging_time_s": float(attrs.get("logging_time", np.nan)),
        "qp_solves": int(ran.sum()),
        "qp_fallbacks": int((status == QpStatus.FALLBACK).sum()),
        "qp_relaxed_solves": int((status == QpStatus.RELAXED).sum()),
        "qp_time_mean_s": float(qp_time.mean()) if qp_time.size else float("nan"),
        "qp_time_median_s": float(np.median(qp_time)) if qp_time.size else float("nan"),
        "qp_time_p99_s": float(np.percentile(qp_time, 99)) if qp_time.size else float("nan"),
        "qp_time_total_s": float(qp_time.sum()),
        "max_slack": float(np.nanmax(ds["slack"].values)) if ds["slack"].size else 0.0,
        "min_pair_distance_m": float(dist.min()) if dist.size else float("inf"),
        "time_below_safe_distance_s": float((min_dist_t < r_s).sum() * dt_log),
        "max_tau_violation": _bound_violation(tau, tau_lo, tau_hi),
        "max_velocity_violation": _bound_violation(commanded, u_lo, u_hi),
        "max_realised_velocity_excess": _bound_violation(nu, u_lo, u_hi),
        "settling_time_s": settling_time_below(t, err, settling_threshold),
        "rms_formation_error_m": float(np.sqrt(np.mean(err[half] ** 2)))
        if half.any()
        else float("nan"),
        "max_formation_error_m": float(err[half].max()) if half.any() else float("nan"),
        "final_formation_error_m": float(err[-1].max()) if t.size else float("nan"),
    }
    m.update(comm_metrics(ds))
    m.update(safety_metrics(ds))
    m["observers"] = observer_metrics(ds)
    m.update(navigation_metrics(ds))
    return m


#: m: a plan further out of its broadcast box than this counts as a breach (solver tolerance).
BREACH_TOLERANCE = 1e-3


def safety_metrics(ds: xr.Dataset) -> dict[str, Any]:
    """The safety layer's counts (docs/safety.md), or {} when the run has no safety layer.

    ``safety_backup_periods``: (period, vehicle) pairs in which the robust rows could not
    all hold (any action but NONE); ``safety_brake_periods``: those that applied the
    braking plan (BRAKE, BRAKE_UNCOMMITTED); ``commitment_breaks``: those whose plan broke
    the commitment (UNCOMMITTED: a failed QP's fallback, BRAKE_UNCOMMITTED: braking out of
    the box; breaches of assumption A4); ``max_tube_error_m``: the largest ||p(k) - y(k|k-1)||;
    ``tube_exceedances``: the pairs in which it exceeded the assumed ``anchor`` (attribute
    ``safety_anchor``); with a broadcast commitment, ``broadcast_breaches``: the pairs whose
    plan left its box (by more than 1 mm), ``max_broadcast_breach_m``: by how much at most.
    """
    if "safety_backup" not in ds:
        return {}
    action = ds["safety_backup"].values
    tube = ds["tube_error"].values
    anchor = float(ds.attrs.get("safety_anchor", np.nan))
    finite = tube[np.isfinite(tube)]
    return {
        "safety_backup_periods": int((action != SafetyAction.NONE).sum()),
        "safety_brake_periods": int(np.isin(action, BRAKING_ACTIONS).sum()),
        "commitment_breaks": int(np.isin(action, A4_BREACHES).sum()),
        "max_tube_error_m": float(finite.max()) if finite.size else 0.0,
        "tube_exceedances": int((finite > anchor).sum()) if np.isfinite(anchor) else 0,
    } | _breach_metrics(ds)


def _breach_metrics(ds: xr.Dataset) -> dict[str, Any]:
    """The broadcast commitment's breaches (docs/safety.md "Broadcast commitment")."""
    if "broadcast_breach" not in ds:
        return {}
    breach = ds["broadcast_breach"].values
    kept = breach[np.isfinite(breach)]
    return {
        "broadcast_breaches": int((kept > BREACH_TOLERANCE).sum()),
        "max_broadcast_breach_m": float(kept.max()) if kept.size else 0.0,
    }


def end_of_period_mask(t: NDArray[np.float64], period: float) -> NDArray[np.bool_]:
    """Samples that are the last logged ones before a controller period boundary.

    With a uniform plant scale, tau_d jumps with tau at every period boundary
    (docs/decisions.md "Observers"), and every observer's error spikes for a few plant steps.
    The samples just before the next jump show the observer's own convergence.
    """
    if t.size < 2:
        return np.zeros(t.size, dtype=bool)
    dt_log = float(t[1] - t[0])
    eps = 1e-9 * max(period, 1.0)
    here = np.floor((t + eps) / period)
    nxt = np.floor((t + dt_log + eps) / period)
    return np.asarray(nxt > here)


def _observer_summary(
    t: NDArray[np.float64], e2: NDArray[np.float64], est: NDArray[np.float64], steady: bool
) -> dict[str, float]:
    """``steady``: settle into 1.1 times the largest error of the last half (the steady
    band) instead of 5 % of the peak (the end-of-period error may never get within 5 % of
    a small peak)."""
    if steady:
        late = t >= (t[0] + t[-1]) / 2
        settle = np.array(
            [
                float(
                    settling_time_absolute(
                        t, e2[:, i], max(1.1 * float(np.max(e2[late, i])), 1e-12)
                    )
                )
                for i in range(e2.shape[1])
            ]
        )
    else:
        settle = np.array([float(settling_time(t, e2[:, i])) for i in range(e2.shape[1])])
    rms_list = []
    max_list = []
    for i in range(e2.shape[1]):
        start = settle[i] if np.isfinite(settle[i]) else t[-1]
        stats = error_statistics(t, e2[:, i], start)
        rms_list.append(float(stats["rms"]))
        max_list.append(float(stats["max"]))
    return {
        "settling_time_s": float(np.nanmax(settle)) if np.isfinite(settle).any() else float("nan"),
        "rms_e2": float(np.sqrt(np.nanmean(np.square(rms_list)))),
        "max_e2_after_settling": float(np.nanmax(max_list)),
        "chattering_per_s": float(
            np.mean([float(np.sum(chattering(t, est[:, i]))) for i in range(est.shape[1])])
        ),
    }


def observer_metrics(ds: xr.Dataset) -> dict[str, dict[str, float]]:
    """Per observer: settling time (5 % of peak band), RMS/max of ||e2|| after it, chattering.

    Each is computed twice: on every logged sample, and on the end-of-period samples only
    (keys with ``_between_jumps``; see :func:`end_of_period_mask`), where the settling time
    is the first time after which ||e2|| stays below 1.1 times its maximum over the last
    half of the run (its steady band).
    """
    if "tau_d_hat_all" not in ds or ds.sizes.get("observer", 0) == 0:
        return {}
    t = ds["time"].values
    tau_d = ds["tau_d"].values
    period = float(ds.attrs.get("controller_period", np.nan))
    mask = end_of_period_mask(t, period) if np.isfinite(period) else np.zeros(t.size, bool)
    out: dict[str, dict[str, float]] = {}
    for o, name in enumerate(ds["observer"].values):
        est = ds["tau_d_hat_all"].values[o]
        e2 = np.linalg.norm(est - tau_d, axis=-1)  # (time, auv)
        row = _observer_summary(t, e2, est, steady=False)
        if mask.sum() > 2:
            between = _observer_summary(t[mask], e2[mask], est[mask], steady=True)
            row.update({f"{k}_between_jumps": v for k, v in between.items()})
        out[str(name)] = row
    return out
