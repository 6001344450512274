"""Figure of true against estimated paths (docs/navigation.md): arrays in, a Figure out.

Presentation only: it takes plain arrays (what a result Dataset holds as ``eta``,
``eta_hat``, ``eta_hat_std``) and returns a :class:`matplotlib.figure.Figure` on the Agg
canvas (pyplot's global state is never touched); writing it is the caller's business.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from auvdmpc.navigation.fleet import BOUND_SIGMAS_95

FloatArray = NDArray[np.float64]


def _check(name: str, arr: FloatArray, shape: tuple[int, ...]) -> FloatArray:
    out = np.asarray(arr, dtype=float)
    if out.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {out.shape}")
    return out


def true_and_estimated_paths(
    time: FloatArray,
    eta: FloatArray,
    eta_hat: FloatArray,
    eta_hat_std: FloatArray,
    *,
    outages: Sequence[tuple[float, float]] = (),
    bound_sigmas: float = BOUND_SIGMAS_95,
    title: str = "True and estimated paths",
) -> Figure:
    """Top view of the true (solid) and estimated (dashed) paths, and the position error.

    Parameters
    ----------
    time
        Sample times [s], (T,).
    eta, eta_hat, eta_hat_std
        True pose, its estimate and the estimate's standard deviations, (T, N, 5).
    outages
        ``(start, end)`` windows [s] without position fixes, shaded in the error panel.
    bound_sigmas
        The error panel shows ``bound_sigmas * sqrt(sum of the position variances)``
        (the reported position bound) beside the error norm.
    title
        Figure title.
    """
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"time: expected at least 2 samples in a 1-D array, got {t.shape}")
    e = np.asarray(eta, dtype=float)
    if e.ndim != 3 or e.shape[0] != t.size or e.shape[2] != 5:
        raise ValueError(f"eta: expected shape ({t.size}, N, 5), got {e.shape}")
    h = _check("eta_hat", eta_hat, e.shape)
    s = _check("eta_hat_std", eta_hat_std, e.shape)
    n = e.shape[1]
    fig = Figure(figsize=(11.0, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    top, err_ax = fig.subplots(1, 2, width_ratios=(1.1, 1.0))
    cmap = colormaps["tab10"]
    err = np.linalg.norm(h[..., :3] - e[..., :3], axis=-1)
    bound = bound_sigmas * np.sqrt(np.sum(s[..., :3] ** 2, axis=-1))
    for i in range(n):
        c = cmap(i % 10)
        top.plot(e[:, i, 1], e[:, i, 0], color=c, lw=1.2, label=f"AUV{i + 1} true")
        top.plot(h[:, i, 1], h[:, i, 0], color=c, lw=0.9, ls="--", label=f"AUV{i + 1} estimate")
        err_ax.plot(t, err[:, i], color=c, lw=0.9, label=f"AUV{i + 1} |p̂ - p|")
        err_ax.plot(t, bound[:, i], color=c, lw=0.8, ls=":")
    for start, end in outages:
        err_ax.axvspan(start, end, color="0.85", zorder=0, label="no fixes")
    top.set_xlabel("y (east) [m]")
    top.set_ylabel("x (north) [m]")
    top.set_aspect("equal", adjustable="datalim")
    top.legend(fontsize=7, ncol=2, loc="best")
    top.set_title("top view")
    err_ax.set_xlabel("t [s]")
    err_ax.set_ylabel("position error [m]")
    err_ax.set_title(f"navigation error (dotted: {bound_sigmas:g} sqrt(tr P_pos))")
    handles, labels = err_ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    err_ax.legend(unique.values(), unique.keys(), fontsize=7, loc="upper right")
    fig.suptitle(title)
    return fig


__all__ = ["true_and_estimated_paths"]
