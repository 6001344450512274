"""Run metrics, computed from the result Dataset alone (definitions in docs/metrics.md)."""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from auvdmpc.metrics.observer import chattering, error_statistics, settling_time

#: Default position-error threshold of ``settling_time_s`` [m] (issue acceptance: 0.5 m).
SETTLING_THRESHOLD_M = 0.5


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
    ran = status >= 0
    qp_time = ds["qp_time"].values[ran]
    ctrl = ds["controller_time"].values
    scheme = str(attrs.get("scheme", ""))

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
        "qp_fallbacks": int((status == 0).sum()),
        "qp_time_mean_s": float(qp_time.mean()) if qp_time.size else float("nan"),
        "qp_time_median_s": float(np.median(qp_time)) if qp_time.size else float("nan"),
        "qp_time_p99_s": float(np.percentile(qp_time, 99)) if qp_time.size else float("nan"),
        "qp_time_total_s": float(qp_time.sum()),
        "max_slack": float(np.nanmax(ds["slack"].values)) if ds["slack"].size else 0.0,
        "min_pair_distance_m": float(dist.min()) if dist.size else float("inf"),
        "time_below_safe_distance_s": float((min_dist_t < r_s).sum() * dt_log),
        "max_tau_violation": _bound_violation(tau, tau_lo, tau_hi),
        "max_velocity_violation": _bound_violation(v_cmd if scheme != "c" else nu, u_lo, u_hi),
        "max_realised_velocity_excess": _bound_violation(nu, u_lo, u_hi),
        "settling_time_s": settling_time_below(t, err, settling_threshold),
        "rms_formation_error_m": float(np.sqrt(np.mean(err[half] ** 2)))
        if half.any()
        else float("nan"),
        "max_formation_error_m": float(err[half].max()) if half.any() else float("nan"),
        "final_formation_error_m": float(err[-1].max()) if t.size else float("nan"),
    }
    m["observers"] = observer_metrics(ds)
    return m


def observer_metrics(ds: xr.Dataset) -> dict[str, dict[str, float]]:
    """Per observer: settling time (5 % of peak band), RMS/max of ||e2|| after it, chattering."""
    if "tau_d_hat_all" not in ds or ds.sizes.get("observer", 0) == 0:
        return {}
    t = ds["time"].values
    tau_d = ds["tau_d"].values
    out: dict[str, dict[str, float]] = {}
    for o, name in enumerate(ds["observer"].values):
        est = ds["tau_d_hat_all"].values[o]
        e2 = np.linalg.norm(est - tau_d, axis=-1)  # (time, auv)
        settle = np.array([settling_time(t, e2[:, i]) for i in range(e2.shape[1])])
        ts = float(np.nanmax(settle)) if np.isfinite(settle).any() else float("nan")
        rms_list = []
        max_list = []
        for i in range(e2.shape[1]):
            stats = error_statistics(t, e2[:, i], settle[i] if np.isfinite(settle[i]) else t[-1])
            rms_list.append(stats["rms"])
            max_list.append(stats["max"])
        out[str(name)] = {
            "settling_time_s": ts,
            "rms_e2": float(np.sqrt(np.nanmean(np.square(rms_list)))),
            "max_e2_after_settling": float(np.nanmax(max_list)),
            "chattering_per_s": float(
                np.mean([chattering(t, est[:, i]) for i in range(est.shape[1])])
            ),
        }
    return out
