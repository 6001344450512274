"""Figures of Section 4 of Zhang et al. (2023), drawn from result Datasets only.

Every function reads result Datasets (docs/results.md) and writes one PNG at :data:`DPI`
dots per inch, atomically (a temporary file in the destination directory, then
``os.replace``), and returns its path. Figures are :class:`matplotlib.figure.Figure`
objects rendered by the Agg canvas, so pyplot's global state and the user's backend are
never touched. Titles name the paper figure each one reproduces; axes carry units.

=====================================  =====================================
function                               paper figure
=====================================  =====================================
:func:`observer_errors`                Figure 4 (||e2|| of eqs. (7), (67), (68))
:func:`trajectories_3d_collision`      Figure 5
:func:`pair_distances`                 Figure 6
:func:`pair_distances_per_run`         Figure 6, any runs
:func:`state_comparison`               Figures 7-16 (:func:`all_state_figures`)
:func:`trajectories_per_scheme`        Figure 17
:func:`forces`                         Figure 18
:func:`formation_errors`               (extra) ||p_i - p_des,i||
:func:`solve_times`                    (extra) QP solve-time histograms
:func:`run_figures`                    the figures that fit any runs
=====================================  =====================================
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import xarray as xr
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from auvdmpc.log_codes import QpStatus
from auvdmpc.metrics.observer import settling_time
from auvdmpc.metrics.run import pair_distances as pair_distance_series
from auvdmpc.metrics.run import position_errors

FloatArray = NDArray[np.float64]

#: Resolution of every PNG [dots per inch].
DPI = 150

#: Display names of the observers a run may log (dimension ``observer``).
OBSERVER_LABELS = {"fteso": "FTESO (7)", "eso": "ESO (67)", "fteso68": "FTESO (68)"}

#: (symbol, unit) of each component of eta and nu (docs/architecture.md conventions).
STATE_COMPONENTS: dict[str, tuple[tuple[str, str], ...]] = {
    "eta": (("x", "m"), ("y", "m"), ("z", "m"), ("θ", "rad"), ("ψ", "rad")),
    "nu": (("u", "m/s"), ("v", "m/s"), ("w", "m/s"), ("q", "rad/s"), ("r", "rad/s")),
}

StateVariable = Literal["eta", "nu"]

#: (paper figure number, variable, component, file name) of Figures 7-16.
STATE_FIGURES: tuple[tuple[int, StateVariable, int, str], ...] = (
    (7, "eta", 0, "fig07_x.png"),
    (8, "eta", 1, "fig08_y.png"),
    (9, "eta", 2, "fig09_z.png"),
    (10, "eta", 3, "fig10_theta.png"),
    (11, "eta", 4, "fig11_psi.png"),
    (12, "nu", 0, "fig12_u.png"),
    (13, "nu", 1, "fig13_v.png"),
    (14, "nu", 2, "fig14_w.png"),
    (15, "nu", 3, "fig15_q.png"),
    (16, "nu", 4, "fig16_r.png"),
)

_FORCE_LABELS = ("X", "Y", "Z", "M", "N")


def _auv_colour(index: int) -> tuple[float, float, float, float]:
    """Colour of AUV number ``index + 1``, the same in every figure."""
    rgba = colormaps["tab10"](index % 10)
    return (float(rgba[0]), float(rgba[1]), float(rgba[2]), float(rgba[3]))


def _new_figure(width: float, height: float) -> Figure:
    """A figure of ``width`` x ``height`` inches on its own Agg canvas."""
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` as PNG to ``path`` atomically; no partial file survives a failure."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format="png", dpi=DPI)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def _require(ds: object, argument: str, variables: Sequence[str]) -> xr.Dataset:
    """Check that ``ds`` is a result Dataset holding ``variables``."""
    if not isinstance(ds, xr.Dataset):
        raise ValueError(f"{argument}: expected an xarray.Dataset, got {type(ds).__name__}")
    missing = [name for name in variables if name not in ds]
    if missing:
        raise ValueError(
            f"{argument}: result Dataset lacks {missing}; expected the variables of docs/results.md"
        )
    return ds


def _require_runs(runs: object, variables: Sequence[str]) -> dict[str, xr.Dataset]:
    """Check that ``runs`` maps labels to result Datasets holding ``variables``."""
    if not isinstance(runs, Mapping) or len(runs) == 0:
        what = (
            f"an empty {type(runs).__name__}" if isinstance(runs, Mapping) else type(runs).__name__
        )
        raise ValueError(f"runs: expected a non-empty mapping label -> Dataset, got {what}")
    return {str(label): _require(ds, f"runs[{label!r}]", variables) for label, ds in runs.items()}


def _attr_float(ds: xr.Dataset, name: str) -> float:
    """A scalar attribute of a result Dataset (docs/results.md "Attributes")."""
    if name not in ds.attrs:
        raise ValueError(f"dataset: attribute {name!r} missing; expected it per docs/results.md")
    return float(ds.attrs[name])


def _attr_vector(ds: xr.Dataset, name: str) -> FloatArray:
    """A 5-vector attribute (bounds) of a result Dataset."""
    if name not in ds.attrs:
        raise ValueError(f"dataset: attribute {name!r} missing; expected it per docs/results.md")
    value = np.asarray(ds.attrs[name], dtype=float).reshape(-1)
    if value.shape != (5,):
        raise ValueError(f"dataset: attribute {name!r} has shape {value.shape}, expected (5,)")
    return value


def _grid(n: int, max_columns: int) -> tuple[int, int]:
    """(rows, columns) of a grid holding ``n`` panels."""
    columns = min(n, max_columns)
    return math.ceil(n / columns), columns


def _observer_label(name: str) -> str:
    return OBSERVER_LABELS.get(name, name)


def _observer_panel(
    ax: Axes,
    t: FloatArray,
    e2: FloatArray,
    names: Sequence[str],
    t_s: float,
    inset: tuple[float, float] | None,
) -> None:
    """One AUV's ||e2|| of every observer (rows of ``e2``), log-scaled, its settling time
    marked; ``inset`` ``(t0, span)`` adds a zoom on the start of the run."""
    panels = [ax]
    if inset is not None:
        t0, span = inset
        zoomed = ax.inset_axes((0.3, 0.4, 0.4, 0.52))
        zoomed.set_xlim(t0, t0 + span)
        zoomed.tick_params(labelsize=7)
        zoomed.set_title(f"first {span:.3g} s", fontsize=7, pad=2)
        panels.append(zoomed)
    for panel in panels:
        for o, name in enumerate(names):
            panel.plot(t, e2[o], lw=1.0, color=f"C{o}", label=_observer_label(name))
        panel.set_yscale("log")
        if np.isfinite(t_s):
            panel.axvline(t_s, color="k", ls="--", lw=0.9)
    if np.isfinite(t_s):
        ax.annotate(
            f"$t_s$ = {t_s:.2f} s",
            xy=(t_s, 0.92),
            xycoords=("data", "axes fraction"),
            xytext=(4, 0),
            textcoords="offset points",
            fontsize=8,
        )


def observer_errors(
    ds: xr.Dataset,
    path: str | Path,
    settling_band: float = 0.05,
    time_window: tuple[float, float] | None = None,
    zoom: float | None = None,
) -> Path:
    """Figure 4: ||e2|| = ||tau_d_hat - tau_d|| per AUV for every observer.

    One panel per AUV (two columns), one line per observer of ``tau_d_hat_all`` (the
    active observer first, docs/results.md), log-scaled. The active observer's settling
    time, :func:`auvdmpc.metrics.observer.settling_time` with ``band=settling_band``, is
    marked by a vertical line and its value. Runs without ``tau_d_hat_all`` show the
    active estimate ``tau_d_hat`` alone.

    Parameters
    ----------
    ds
        Result Dataset with ``tau_d`` and ``tau_d_hat_all`` (or ``tau_d_hat``).
    path
        Destination PNG; the figure is 6 x 3.6 inches per panel at :data:`DPI`.
    settling_band
        Relative band of the settling time, in (0, 1).
    time_window
        ``(t0, t1)`` in seconds to zoom on, or None for the whole run.
    zoom
        Span [s] of an inset showing the start of the run, where the observers converge.
        None: four times the slowest observer's settling time, at least 5 s. The inset is
        drawn only when the span is under half of the plotted time.

    Returns
    -------
    Path
        ``path``.
    """
    ds = _require(ds, "ds", ("tau_d",))
    if not 0.0 < settling_band < 1.0:
        raise ValueError(f"settling_band: expected a value in (0, 1), got {settling_band}")
    if "tau_d_hat_all" in ds and ds.sizes.get("observer", 0) > 0:
        names = [str(name) for name in ds["observer"].values]
        estimates = ds["tau_d_hat_all"].values
    elif "tau_d_hat" in ds:
        names = ["active observer"]
        estimates = ds["tau_d_hat"].values[None]
    else:
        raise ValueError("ds: expected tau_d_hat_all or tau_d_hat (docs/results.md)")
    t = ds["time"].values
    e2 = np.linalg.norm(estimates - ds["tau_d"].values[None], axis=-1)  # (observer, time, auv)
    if zoom is not None and not zoom > 0.0:
        raise ValueError(f"zoom: expected a positive span in seconds or None, got {zoom}")
    if zoom is None:
        every = settling_time(t, e2.transpose(1, 0, 2).reshape(t.size, -1), band=settling_band)
        finite = np.asarray(every)[np.isfinite(every)]
        zoom = max(5.0, 4.0 * float(finite.max())) if finite.size else 5.0
    t0, t1 = time_window if time_window is not None else (float(t[0]), float(t[-1]))
    auvs = ds["auv"].values
    rows, columns = _grid(auvs.size, 2)
    fig = _new_figure(6.0 * columns, 3.6 * rows)
    axes = fig.subplots(rows, columns, squeeze=False, sharex=True)
    for i, auv in enumerate(auvs):
        ax = axes.flat[i]
        t_s = float(settling_time(t, e2[0, :, i], band=settling_band))
        inset = (t0, zoom) if zoom < 0.5 * (t1 - t0) else None
        _observer_panel(ax, t, e2[:, :, i], names, t_s, inset)
        ax.set_title(f"AUV{auv}")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("$\\|e_{i2}\\|$ [N, N m]")
        ax.grid(True, which="both", alpha=0.3)
        if time_window is not None:
            ax.set_xlim(*time_window)
        ax.legend(handles=ax.get_lines()[: len(names)], fontsize=8, loc="upper right")
    for ax in axes.flat[auvs.size :]:
        ax.set_visible(False)
    fig.suptitle(
        "Fig. 4 analogue: compound-disturbance estimation error "
        f"(settling band {100 * settling_band:g} % of the peak)"
    )
    return _save(fig, path)


def _closest_pair(ds: xr.Dataset) -> tuple[float, int, int, int]:
    """(distance, time index, AUV index i, AUV index j) of the closest approach of a run."""
    dist, pairs = pair_distance_series(ds)
    if not pairs:
        raise ValueError(f"ds: expected at least 2 AUVs for pair distances, got {ds.sizes['auv']}")
    k, p = np.unravel_index(int(np.argmin(dist)), dist.shape)
    i, j = pairs[p]
    return float(dist[k, p]), int(k), i - 1, j - 1


def _trajectory_axes(ax: Any, ds: xr.Dataset, title: str, legend: bool) -> None:
    """Draw every AUV's path, its start and end, and the reference on a 3-D axes."""
    eta = ds["eta"].values
    ref = ds["eta_ref"].values
    ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k--", lw=1.0, label="reference $\\eta_r$")
    for i, auv in enumerate(ds["auv"].values):
        colour = _auv_colour(i)
        ax.plot(eta[:, i, 0], eta[:, i, 1], eta[:, i, 2], color=colour, lw=1.2, label=f"AUV{auv}")
        ax.scatter(*eta[0, i, :3], color=colour, marker="o", s=25)
        ax.scatter(*eta[-1, i, :3], color=colour, marker="s", s=25)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m] (NED)")
    # Constrained layout ignores 3-D axis labels; a smaller box keeps the z label inside.
    ax.set_box_aspect(None, zoom=0.85)
    ax.set_title(title, fontsize=10)
    if legend:
        ax.legend(fontsize=7, loc="upper left", title="o start, □ end", title_fontsize=7)


def trajectories_3d_collision(
    ds_without: xr.Dataset, ds_with: xr.Dataset, path: str | Path
) -> Path:
    """Figure 5: 3-D trajectories without (top) and with (bottom) collision avoidance.

    Each panel shows every AUV's position (start circle, end square) and the reference of
    eq. (66); the closest approach of the run is marked with red crosses when it is
    closer than ``r_s``.

    Parameters
    ----------
    ds_without, ds_with
        Result Datasets of the same scenario without and with the constraints (26)-(28).
    path
        Destination PNG, 8 x 12 inches at :data:`DPI`.

    Returns
    -------
    Path
        ``path``.
    """
    needed = ("eta", "eta_ref")
    panels = (
        (_require(ds_without, "ds_without", needed), "without collision avoidance"),
        (_require(ds_with, "ds_with", needed), "with collision avoidance"),
    )
    fig = _new_figure(8.0, 12.0)
    for row, (ds, what) in enumerate(panels):
        ax = fig.add_subplot(2, 1, row + 1, projection="3d")
        d_min, k, i, j = _closest_pair(ds)
        r_s = _attr_float(ds, "r_s")
        title = f"{what}: closest pair AUV{i + 1}-AUV{j + 1}, {d_min:.2f} m (r_s = {r_s:g} m)"
        _trajectory_axes(ax, ds, title, legend=row == 0)
        if d_min < r_s:
            pos = ds["eta"].values[k, [i, j], :3]
            ax.scatter(pos[:, 0], pos[:, 1], pos[:, 2], color="red", marker="x", s=80)
    fig.suptitle("Fig. 5 analogue: 3-D formation trajectories without (top) / with (bottom) CA")
    return _save(fig, path)


def _pair_distance_figure(
    panels: Mapping[str, xr.Dataset], path: str | Path, t_max: float | None, title: str
) -> Path:
    """Every pair's distance versus time, one panel per entry of ``panels``, r_s and r_d drawn."""
    if t_max is not None and not t_max > 0.0:
        raise ValueError(f"t_max: expected a positive time or None, got {t_max}")
    fig = _new_figure(10.0, 4.0 * len(panels))
    axes = fig.subplots(len(panels), 1, squeeze=False)[:, 0]
    for ax, (what, ds) in zip(axes, panels.items(), strict=True):
        t = ds["time"].values
        dist, pairs = pair_distance_series(ds)
        for p, (i, j) in enumerate(pairs):
            ax.plot(t, dist[:, p], lw=1.1, label=f"AUV{i}-AUV{j} (min {dist[:, p].min():.2f} m)")
        r_s, r_d = _attr_float(ds, "r_s"), _attr_float(ds, "r_d")
        ax.axhline(r_s, color="red", ls="--", lw=1.2, label=f"safe distance $r_s$ = {r_s:g} m")
        ax.axhline(r_d, color="orange", ls=":", lw=1.2, label=f"detection $r_d$ = {r_d:g} m")
        ax.set_xlim(t[0], t[-1] if t_max is None else min(t_max, t[-1]))
        ax.set_ylim(bottom=0.0)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("distance $\\|p_i - p_j\\|$ [m]")
        ax.set_title(what)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.suptitle(title)
    return _save(fig, path)


def pair_distances(
    ds_without: xr.Dataset,
    ds_with: xr.Dataset,
    path: str | Path,
    t_max: float | None = 100.0,
) -> Path:
    """Figure 6: every pair's distance versus time without (top) and with (bottom) CA.

    The safe distance ``r_s`` and detection distance ``r_d`` (dataset attributes) are drawn
    as horizontal lines; each pair's legend entry gives its minimum distance.

    Parameters
    ----------
    ds_without, ds_with
        Result Datasets without and with the collision-avoidance constraints.
    path
        Destination PNG, 10 x 8 inches at :data:`DPI`.
    t_max
        Upper time limit of the axes [s] (the formation-building stage matters most), or
        None for the whole run.

    Returns
    -------
    Path
        ``path``.
    """
    panels = {
        "without collision avoidance": _require(ds_without, "ds_without", ("eta",)),
        "with collision avoidance": _require(ds_with, "ds_with", ("eta",)),
    }
    return _pair_distance_figure(
        panels, path, t_max, "Fig. 6 analogue: relative distances among AUVs"
    )


def pair_distances_per_run(
    runs: Mapping[str, xr.Dataset], path: str | Path, t_max: float | None = None
) -> Path:
    """Every pair's distance versus time against r_s and r_d, one panel per run (Figure 6).

    Parameters
    ----------
    runs
        Label -> result Dataset of at least two AUVs.
    path
        Destination PNG, 10 x 4 inches per run at :data:`DPI`.
    t_max
        Upper time limit of the axes [s], or None for the whole run.

    Returns
    -------
    Path
        ``path``.
    """
    checked = _require_runs(runs, ("eta",))
    return _pair_distance_figure(
        checked, path, t_max, "Relative distances among AUVs against r_s and r_d"
    )


def _desired_series(ds: xr.Dataset, variable: str) -> FloatArray | None:
    """The desired value of ``variable``: eta_des for eta, v_cmd for nu (None if absent)."""
    name = "eta_des" if variable == "eta" else "v_cmd"
    if name not in ds:
        return None
    values = np.asarray(ds[name].values, dtype=float)
    return values if np.isfinite(values).any() else None


def state_comparison(
    runs: Mapping[str, xr.Dataset],
    variable: StateVariable,
    component: int,
    path: str | Path,
) -> Path:
    """Figures 7-16: one state component per AUV, one panel per scheme.

    Solid lines are the true state; dashed lines of the same colour the desired value
    (``eta_des`` for eta; ``v_cmd``, the outer-loop reference, for nu where the run has
    one: scheme (c) has none).

    Parameters
    ----------
    runs
        Label -> result Dataset, one panel per entry in order.
    variable
        ``"eta"`` (Figures 7-11) or ``"nu"`` (Figures 12-16).
    component
        0-4, the index into eta = [x, y, z, theta, psi] or nu = [u, v, w, q, r].
    path
        Destination PNG, 5 x 4.5 inches per panel at :data:`DPI`.

    Returns
    -------
    Path
        ``path``.
    """
    if variable not in STATE_COMPONENTS:
        raise ValueError(f"variable: expected 'eta' or 'nu', got {variable!r}")
    if not isinstance(component, int | np.integer) or not 0 <= component <= 4:
        raise ValueError(f"component: expected an integer in 0..4, got {component!r}")
    checked = _require_runs(runs, (variable,))
    symbol, unit = STATE_COMPONENTS[variable][component]
    figure_number = 7 + 5 * (variable == "nu") + component
    fig = _new_figure(5.0 * len(checked), 4.5)
    axes = fig.subplots(1, len(checked), squeeze=False, sharey=True)[0]
    for ax, (label, ds) in zip(axes, checked.items(), strict=True):
        t = ds["time"].values
        values = ds[variable].values[..., component]
        desired = _desired_series(ds, variable)
        for i, auv in enumerate(ds["auv"].values):
            colour = _auv_colour(i)
            ax.plot(t, values[:, i], color=colour, lw=1.1, label=f"AUV{auv}")
            if desired is not None:
                ax.plot(t, desired[:, i, component], color=colour, lw=1.0, ls="--")
        reference = "desired (dashed)" if desired is not None else "no velocity reference"
        ax.set_title(f"{label}\n{reference}", fontsize=10)
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel(f"{symbol} [{unit}]")
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle(f"Fig. {figure_number} analogue: state {symbol}$_i$ of the AUV formation")
    return _save(fig, path)


def all_state_figures(runs: Mapping[str, xr.Dataset], out_dir: str | Path) -> list[Path]:
    """Figures 7-16 as ``fig07_x.png`` ... ``fig16_r.png`` in ``out_dir``.

    See :func:`state_comparison`; the file names are :data:`STATE_FIGURES`.
    """
    directory = Path(out_dir)
    return [
        state_comparison(runs, variable, component, directory / name)
        for _, variable, component, name in STATE_FIGURES
    ]


def trajectories_per_scheme(runs: Mapping[str, xr.Dataset], path: str | Path) -> Path:
    """Figure 17: 3-D trajectories of the formation, one panel per scheme.

    Parameters
    ----------
    runs
        Label -> result Dataset.
    path
        Destination PNG, 5.5 x 5.5 inches per panel at :data:`DPI`.

    Returns
    -------
    Path
        ``path``.
    """
    checked = _require_runs(runs, ("eta", "eta_ref"))
    n = len(checked)
    fig = _new_figure(5.5 * n, 5.5)
    for col, (label, ds) in enumerate(checked.items()):
        ax = fig.add_subplot(1, n, col + 1, projection="3d")
        _trajectory_axes(ax, ds, label, legend=col == 0)
    fig.suptitle("Fig. 17 analogue: 3-D trajectories of the AUV formation under each scheme")
    return _save(fig, path)


def _plot_bounded(
    ax: Axes,
    t: FloatArray,
    tau: FloatArray,
    components: Sequence[int],
    lo: FloatArray,
    hi: FloatArray,
) -> None:
    """Plot the force components ``components`` with their bounds dashed in the same colour."""
    for n, c in enumerate(components):
        colour = f"C{n}"
        ax.plot(t, tau[:, c], color=colour, lw=1.0, label=_FORCE_LABELS[c])
        ax.axhline(lo[c], color=colour, ls="--", lw=0.8)
        ax.axhline(hi[c], color=colour, ls="--", lw=0.8)


def forces(runs: Mapping[str, xr.Dataset], path: str | Path, auv: int = 1) -> Path:
    """Figure 18: forces (X, Y, Z) and moments (M, N) of one AUV per scheme, bounds dashed.

    Row r holds run r: forces on the left (the paper's a1, b1, c1), moments on the right
    (a2, b2, c2). The dashed lines are ``tau_min`` and ``tau_max`` of the dataset.

    Parameters
    ----------
    runs
        Label -> result Dataset.
    path
        Destination PNG, 12 x 3.2 inches per run at :data:`DPI`.
    auv
        Vehicle number (1-based, the ``auv`` coordinate).

    Returns
    -------
    Path
        ``path``.
    """
    checked = _require_runs(runs, ("tau",))
    fig = _new_figure(12.0, 3.2 * len(checked))
    axes = fig.subplots(len(checked), 2, squeeze=False, sharex=True)
    for row, (label, ds) in enumerate(checked.items()):
        numbers = ds["auv"].values.tolist()
        if auv not in numbers:
            raise ValueError(f"auv: expected one of {numbers}, got {auv!r}")
        t = ds["time"].values
        tau = ds["tau"].sel(auv=auv).values
        lo, hi = _attr_vector(ds, "tau_min"), _attr_vector(ds, "tau_max")
        # The paper names the panels a1, a2, b1, ... after the scheme.
        panel = str(ds.attrs.get("scheme", chr(ord("a") + row)))
        for col, (components, unit, what) in enumerate(
            (((0, 1, 2), "N", "forces"), ((3, 4), "N m", "moments"))
        ):
            ax = axes[row, col]
            _plot_bounded(ax, t, tau, components, lo, hi)
            ax.set_title(f"{label}: {what} (panel {panel}{col + 1})", fontsize=10)
            ax.set_ylabel(f"{what} [{unit}]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8, loc="upper right", ncols=len(components))
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"Fig. 18 analogue: control forces and moments of AUV{auv} (bounds dashed)")
    return _save(fig, path)


def formation_errors(runs: Mapping[str, xr.Dataset], path: str | Path) -> Path:
    """Position error ||p_i - p_des,i|| per AUV versus time, one log-scaled panel per run.

    Parameters
    ----------
    runs
        Label -> result Dataset.
    path
        Destination PNG, 5 x 4 inches per panel at :data:`DPI`.

    Returns
    -------
    Path
        ``path``.
    """
    checked = _require_runs(runs, ("eta", "eta_des"))
    fig = _new_figure(5.0 * len(checked), 4.0)
    axes = fig.subplots(1, len(checked), squeeze=False, sharey=True)[0]
    for ax, (label, ds) in zip(axes, checked.items(), strict=True):
        t = ds["time"].values
        err = position_errors(ds)
        for i, auv in enumerate(ds["auv"].values):
            ax.plot(t, err[:, i], color=_auv_colour(i), lw=1.0, label=f"AUV{auv}")
        ax.set_yscale("log")
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("time [s]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("$\\|p_i - p_{des,i}\\|$ [m]")
    axes[0].legend(fontsize=8)
    fig.suptitle("Formation position error of every AUV")
    return _save(fig, path)


def solve_times(runs: Mapping[str, xr.Dataset], path: str | Path) -> Path:
    """Histograms of the QP solve time per scheme, one panel per loop (outer, inner).

    Only QPs that ran (``qp_status`` not :attr:`~auvdmpc.log_codes.QpStatus.NOT_RUN`) count;
    scheme (c) logs its single QP under ``outer`` (docs/results.md). Bins are logarithmic and
    shared by all runs.

    Parameters
    ----------
    runs
        Label -> result Dataset.
    path
        Destination PNG, 12 x 4.5 inches at :data:`DPI`.

    Returns
    -------
    Path
        ``path``.
    """
    checked = _require_runs(runs, ("qp_time", "qp_status"))
    samples: dict[str, dict[str, FloatArray]] = {"outer": {}, "inner": {}}
    for label, ds in checked.items():
        for loop in samples:
            ran = ds["qp_status"].sel(loop=loop).values != QpStatus.NOT_RUN
            times = ds["qp_time"].sel(loop=loop).values[ran]
            samples[loop][label] = 1e3 * times[np.isfinite(times) & (times > 0.0)]
    every = np.concatenate([s for loop in samples.values() for s in loop.values()])
    if every.size == 0:
        raise ValueError("runs: no QP ran in any run (every qp_status is -1)")
    bins = np.geomspace(every.min(), every.max() * 1.0001, 41)
    fig = _new_figure(12.0, 4.5)
    axes = fig.subplots(1, 2, squeeze=False)[0]
    for ax, (loop, per_run) in zip(axes, samples.items(), strict=True):
        for n, (label, ms) in enumerate(per_run.items()):
            if ms.size == 0:
                continue
            stats = f"mean {ms.mean():.3g} ms, p99 {np.percentile(ms, 99):.3g} ms"
            ax.hist(
                ms, bins=bins, histtype="step", lw=1.4, color=f"C{n}", label=f"{label}\n{stats}"
            )
        ax.set_xscale("log")
        ax.set_xlabel("QP solve time [ms]")
        ax.set_ylabel("QP solves [count]")
        ax.set_title(f"{loop} loop")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle("QP solve times per scheme (Table 2 context)")
    return _save(fig, path)


def _has_estimates(ds: xr.Dataset) -> bool:
    """Whether a run logged a disturbance estimate (scheme (c) has no observer)."""
    if "tau_d" not in ds:
        return False
    if "tau_d_hat_all" in ds and ds.sizes.get("observer", 0) > 0:
        return True
    return "tau_d_hat" in ds and bool(np.isfinite(ds["tau_d_hat"].values).any())


def _has_solves(ds: xr.Dataset) -> bool:
    return "qp_status" in ds and "qp_time" in ds and bool((ds["qp_status"].values >= 0).any())


def run_figures(runs: Mapping[str, xr.Dataset], out_dir: str | Path) -> list[tuple[str, Path]]:
    """The figures that fit any runs, side by side: ``(title, path)`` of each, in order.

    3-D paths with the reference (:func:`trajectories_per_scheme`), formation errors
    (:func:`formation_errors`), pair distances against r_s (:func:`pair_distances_per_run`,
    runs of two AUVs or more), forces and moments of AUV1 against their bounds
    (:func:`forces`), observer errors (:func:`observer_errors`, one figure per run that has
    an observer) and QP solve times (:func:`solve_times`, runs whose QPs ran). The files are
    ``out_dir/paths.png``, ``formation_errors.png``, ``pair_distances.png``,
    ``forces.png``, ``observer_errors_<n>.png`` and ``solve_times.png``.
    """
    checked = _require_runs(runs, ("eta", "eta_ref", "eta_des", "tau"))
    directory = Path(out_dir)
    figures = [
        ("3-D paths with the reference", trajectories_per_scheme(checked, directory / "paths.png")),
        (
            "Formation position errors",
            formation_errors(checked, directory / "formation_errors.png"),
        ),
    ]
    pairs = {label: ds for label, ds in checked.items() if ds.sizes["auv"] >= 2}
    if pairs:
        figures.append(
            (
                "Pair distances against r_s",
                pair_distances_per_run(pairs, directory / "pair_distances.png"),
            )
        )
    figures.append(
        (
            "Forces and moments of AUV1 against their bounds",
            forces(checked, directory / "forces.png"),
        )
    )
    for n, (label, ds) in enumerate(checked.items()):
        if _has_estimates(ds):
            path = observer_errors(ds, directory / f"observer_errors_{n}.png")
            figures.append((f"Observer errors: {label}", path))
    solved = {label: ds for label, ds in checked.items() if _has_solves(ds)}
    if solved:
        figures.append(("QP solve times", solve_times(solved, directory / "solve_times.png")))
    return figures
