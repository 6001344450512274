"""Navigation metrics of a run with a ``navigation`` section (docs/metrics.md, docs/navigation.md).

From the result Dataset alone: the estimate ``eta_hat``, ``nu_hat`` against the true
``eta``, ``nu``; the filter's NEES per period (``nav_nees``) against its chi-square band;
the formation error from the TRUE positions after the filters have settled.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray
from scipy.stats import chi2

#: Time after which the "settled" navigation and formation metrics are taken [s].
SETTLED_AFTER_S = 60.0

#: Degrees of freedom of the logged NEES ([eta, nu]).
NEES_DOF = 10

#: Two-sided probability of the NEES band.
NEES_BAND = 0.95


def navigation_position_errors(ds: xr.Dataset) -> NDArray[np.float64]:
    """||p_hat_i(t) - p_i(t)|| per logged sample and vehicle, shape (time, auv)."""
    diff = ds["eta_hat"].values[..., :3] - ds["eta"].values[..., :3]
    return np.asarray(np.linalg.norm(diff, axis=-1))


def nees_band(n_samples: int) -> tuple[float, float]:
    """95 % band of the mean of ``n_samples`` independent chi-square(10) NEES values."""
    if n_samples < 1:
        raise ValueError(f"n_samples: expected >= 1, got {n_samples!r}")
    k = NEES_DOF * n_samples
    lo, hi = chi2.ppf([(1 - NEES_BAND) / 2, (1 + NEES_BAND) / 2], k) / n_samples
    return float(lo), float(hi)


def fraction_in_band(nees: NDArray[np.float64]) -> float:
    """Share of the rows (periods) whose mean over the columns lies inside :func:`nees_band`."""
    arr = np.asarray(nees, dtype=float)
    rows = arr[np.isfinite(arr).all(axis=1)]
    if rows.size == 0:
        return float("nan")
    lo, hi = nees_band(rows.shape[1])
    mean = rows.mean(axis=1)
    return float(np.mean((mean >= lo) & (mean <= hi)))


def _rms(x: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def navigation_metrics(ds: xr.Dataset, *, settled_after: float = SETTLED_AFTER_S) -> dict[str, Any]:
    """The navigation metrics of docs/metrics.md ({} for a run without navigation)."""
    if "eta_hat" not in ds:
        return {}
    t = ds["time"].values
    late = t >= settled_after
    nav = navigation_position_errors(ds)
    vel = np.linalg.norm(ds["nu_hat"].values[..., :3] - ds["nu"].values[..., :3], axis=-1)
    true_err = np.linalg.norm(ds["eta"].values[..., :3] - ds["eta_des"].values[..., :3], axis=-1)
    nees = ds["nav_nees"].values
    per_late = ds["period"].values >= settled_after
    bound = ds["position_bound"].values
    return {
        "rms_navigation_error_m": _rms(nav),
        "rms_navigation_error_settled_m": _rms(nav[late]),
        "max_navigation_error_settled_m": float(nav[late].max()) if late.any() else float("nan"),
        "rms_navigation_velocity_error_mps": _rms(vel),
        "rms_formation_error_settled_m": _rms(true_err[late]),
        "max_formation_error_settled_m": float(true_err[late].max())
        if late.any()
        else float("nan"),
        "mean_nees": float(np.nanmean(nees)) if nees.size else float("nan"),
        "nees_in_band_fraction": fraction_in_band(nees[per_late]),
        "max_position_bound_settled_m": float(np.nanmax(bound[per_late]))
        if per_late.any()
        else float("nan"),
    }


__all__ = [
    "NEES_DOF",
    "SETTLED_AFTER_S",
    "fraction_in_band",
    "navigation_metrics",
    "navigation_position_errors",
    "nees_band",
]
