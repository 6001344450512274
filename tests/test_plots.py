"""Figures of Section 4 (auvdmpc.plots) drawn from synthetic result Datasets.

The synthetic runs (tests/synthetic.py) have known content: AUV1 and AUV2 come to exactly
1.5 m (without CA) or 3.4 m (with CA) at t = 8 s, the bounds are the Section 4 ones, scheme
(c) has no velocity reference. The tests check pixel sizes against the documented figure
sizes, what is drawn against those known values, and the atomic write.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import xarray as xr
from matplotlib.figure import Figure

from auvdmpc import plots
from auvdmpc.metrics.observer import settling_time
from synthetic import TAU_MAX, TAU_MIN, synthetic_result, synthetic_runs

DURATION = 20.0


@pytest.fixture(scope="module")
def runs() -> dict[str, xr.Dataset]:
    return synthetic_runs(duration=DURATION)


@pytest.fixture(scope="module")
def without_ca() -> xr.Dataset:
    return synthetic_result("a", collision_avoidance=False, duration=DURATION)


@pytest.fixture(scope="module")
def with_ca() -> xr.Dataset:
    return synthetic_result("a", collision_avoidance=True, duration=DURATION)


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from the IHDR chunk of a PNG file (PNG specification, section 11.2.2)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return int(width), int(height)


@pytest.fixture
def captured(monkeypatch: pytest.MonkeyPatch) -> list[Figure]:
    """Figures passed to plots._save, so a test can inspect what was drawn."""
    figures: list[Figure] = []
    original = plots._save

    def keep(fig: Figure, path: str | Path) -> Path:
        figures.append(fig)
        return original(fig, path)

    monkeypatch.setattr(plots, "_save", keep)
    return figures


# Expected pixel sizes at 150 dpi from the sizes the docstrings promise (3 runs, 4 AUVs).
FIGURES: list[tuple[str, Callable[..., Path], tuple[int, int]]] = [
    ("observer", lambda r, wo, w, p: plots.observer_errors(w, p), (1800, 1080)),
    ("traj3d", lambda r, wo, w, p: plots.trajectories_3d_collision(wo, w, p), (1200, 1800)),
    ("pairs", lambda r, wo, w, p: plots.pair_distances(wo, w, p), (1500, 1200)),
    ("state", lambda r, wo, w, p: plots.state_comparison(r, "eta", 2, p), (2250, 675)),
    ("scheme3d", lambda r, wo, w, p: plots.trajectories_per_scheme(r, p), (2475, 825)),
    ("forces", lambda r, wo, w, p: plots.forces(r, p, auv=1), (1800, 1440)),
    ("formation", lambda r, wo, w, p: plots.formation_errors(r, p), (2250, 600)),
    ("solve", lambda r, wo, w, p: plots.solve_times(r, p), (1800, 675)),
]


@pytest.mark.parametrize(("name", "draw", "size"), FIGURES, ids=[f[0] for f in FIGURES])
def test_every_figure_writes_a_png_of_the_documented_size(
    name: str,
    draw: Callable[..., Path],
    size: tuple[int, int],
    runs: dict[str, xr.Dataset],
    without_ca: xr.Dataset,
    with_ca: xr.Dataset,
    tmp_path: Path,
) -> None:
    target = tmp_path / "sub" / f"{name}.png"
    written = draw(runs, without_ca, with_ca, target)
    assert written == target
    assert target.stat().st_size > 10_000  # a blank 1800 x 1080 PNG is far smaller
    assert png_size(target) == size
    assert sorted(p.name for p in target.parent.iterdir()) == [target.name]


def test_all_state_figures_are_figures_7_to_16(with_ca: xr.Dataset, tmp_path: Path) -> None:
    paths = plots.all_state_figures({"(a)": with_ca}, tmp_path)
    expected = [
        "fig07_x.png", "fig08_y.png", "fig09_z.png", "fig10_theta.png", "fig11_psi.png",
        "fig12_u.png", "fig13_v.png", "fig14_w.png", "fig15_q.png", "fig16_r.png",
    ]  # fmt: skip
    assert [p.name for p in paths] == expected
    assert all(png_size(p) == (750, 675) for p in paths)  # one 5 x 4.5 in panel


def _line_labels(fig: Figure) -> list[str]:
    return [str(line.get_label()) for ax in fig.axes for line in ax.get_lines()]


def test_pair_distances_mark_r_s_r_d_and_the_designed_closest_approach(
    without_ca: xr.Dataset, with_ca: xr.Dataset, captured: list[Figure], tmp_path: Path
) -> None:
    plots.pair_distances(without_ca, with_ca, tmp_path / "f.png", t_max=60.0)
    (fig,) = captured
    top, bottom = fig.axes[:2]
    for ax, closest in ((top, 1.5), (bottom, 3.4)):
        labels = [str(line.get_label()) for line in ax.get_lines()]
        assert len(labels) == 6 + 2  # 4 AUVs: 6 pairs, plus r_s and r_d
        assert f"AUV1-AUV2 (min {closest:.2f} m)" in labels
        flat = {lab: line for lab, line in zip(labels, ax.get_lines(), strict=True)}
        assert np.allclose(flat["safe distance $r_s$ = 3 m"].get_ydata(), 3.0)
        assert np.allclose(flat["detection $r_d$ = 6 m"].get_ydata(), 6.0)
        assert ax.get_xlim()[1] == pytest.approx(DURATION)  # t_max beyond the run: clipped


def test_closest_approach_below_r_s_is_marked_only_without_ca(
    without_ca: xr.Dataset, with_ca: xr.Dataset, captured: list[Figure], tmp_path: Path
) -> None:
    plots.trajectories_3d_collision(without_ca, with_ca, tmp_path / "f.png")
    (fig,) = captured
    top, bottom = fig.axes[:2]
    assert "AUV1-AUV2, 1.50 m" in top.get_title()
    assert "AUV1-AUV2, 3.40 m" in bottom.get_title()

    def crosses(ax: Any) -> int:
        return sum(1 for c in ax.collections if c.get_sizes().size and c.get_sizes()[0] == 80)

    assert crosses(top) == 1 and crosses(bottom) == 0


def test_forces_draw_the_section_4_bounds(
    runs: dict[str, xr.Dataset], captured: list[Figure], tmp_path: Path
) -> None:
    plots.forces(runs, tmp_path / "f.png", auv=2)
    (fig,) = captured
    assert len(fig.axes) == 2 * len(runs)
    force_ax, moment_ax = fig.axes[0], fig.axes[1]
    for ax, comps in ((force_ax, (0, 1, 2)), (moment_ax, (3, 4))):
        horizontal = sorted(
            float(np.asarray(line.get_ydata())[0])
            for line in ax.get_lines()
            if line.get_linestyle() == "--"
        )
        assert horizontal == sorted([*TAU_MIN[list(comps)], *TAU_MAX[list(comps)]])
    # The plotted series is AUV2's X force.
    first = next(iter(runs.values()))
    x_line = force_ax.get_lines()[0]
    np.testing.assert_array_equal(x_line.get_ydata(), first["tau"].values[:, 1, 0])


def test_state_comparison_dashes_the_desired_value_where_it_exists(
    runs: dict[str, xr.Dataset], captured: list[Figure], tmp_path: Path
) -> None:
    plots.state_comparison(runs, "nu", 0, tmp_path / "u.png")
    plots.state_comparison(runs, "eta", 4, tmp_path / "psi.png")
    nu_fig, eta_fig = captured
    dashed_nu = [sum(ln.get_linestyle() == "--" for ln in ax.get_lines()) for ax in nu_fig.axes]
    assert dashed_nu == [4, 4, 0]  # scheme (c) has no v_cmd (docs/results.md: NaN)
    dashed_eta = [sum(ln.get_linestyle() == "--" for ln in ax.get_lines()) for ax in eta_fig.axes]
    assert dashed_eta == [4, 4, 4]
    first = next(iter(runs.values()))
    desired = [ln for ln in eta_fig.axes[0].get_lines() if ln.get_linestyle() == "--"]
    np.testing.assert_array_equal(desired[3].get_ydata(), first["eta_des"].values[:, 3, 4])
    assert "Fig. 11" in str(eta_fig.get_suptitle()) and "Fig. 12" in str(nu_fig.get_suptitle())
    assert eta_fig.axes[0].get_ylabel() == "ψ [rad]"


def test_observer_errors_mark_the_active_observers_settling_time(
    with_ca: xr.Dataset, captured: list[Figure], tmp_path: Path
) -> None:
    plots.observer_errors(with_ca, tmp_path / "f.png", settling_band=0.05)
    (fig,) = captured
    t = with_ca["time"].values
    for i, ax in enumerate(fig.axes[:4]):
        assert ax.get_yscale() == "log"
        labels = [str(ln.get_label()) for ln in ax.get_lines()]
        assert labels[:3] == ["FTESO (7)", "ESO (67)", "FTESO (68)"]
        # ||e2|| recomputed independently from the logged estimate and the true tau_d.
        e2 = np.linalg.norm(
            with_ca["tau_d_hat_all"].values[0, :, i] - with_ca["tau_d"].values[:, i], axis=-1
        )
        np.testing.assert_allclose(np.asarray(ax.get_lines()[0].get_ydata()), e2)
        vertical = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
        assert len(vertical) == 1
        t_s = float(np.asarray(vertical[0].get_xdata())[0])
        assert t_s == settling_time(t, e2, band=0.05)
        # The synthetic FTESO error is |tau_d(0)| (1 - t / 1.5)^2 on a 1e-3 N floor: it
        # enters the 5 % band at 1.5 (1 - sqrt(0.05)) = 1.16 s.
        assert 1.1 <= t_s <= 1.3


def test_observer_errors_inset_zooms_on_the_convergence(
    captured: list[Figure], tmp_path: Path
) -> None:
    long_run = synthetic_result("a", duration=60.0)
    plots.observer_errors(long_run, tmp_path / "f.png")
    plots.observer_errors(long_run, tmp_path / "g.png", zoom=40.0)
    auto, wide = captured
    # The slowest synthetic observer (ESO, ramp over 5 s) enters its 5 % band at
    # 5 (1 - sqrt(0.05)) = 3.88 s, so the automatic inset spans about 4 x 3.9 s.
    for ax in auto.axes[:4]:
        (inset,) = ax.child_axes
        assert inset.get_xlim()[0] == 0.0
        assert 15.0 <= inset.get_xlim()[1] <= 16.5
        assert inset.get_yscale() == "log" and len(inset.get_lines()) == 3 + 1
    assert all(not ax.child_axes for ax in wide.axes)  # 40 s is not under half of 60 s


def test_solve_times_count_only_qps_that_ran(
    runs: dict[str, xr.Dataset], captured: list[Figure], tmp_path: Path
) -> None:
    plots.solve_times(runs, tmp_path / "f.png")
    (fig,) = captured
    outer, inner = fig.axes[:2]
    assert len(outer.patches) == 3 and len(inner.patches) == 2  # (c) has no inner QP
    for ax, loop in ((outer, "outer"), (inner, "inner")):
        labels = ax.get_legend_handles_labels()[1]
        for label, ds in zip(labels, runs.values(), strict=False):
            ran = ds["qp_status"].sel(loop=loop).values >= 0
            ms = 1e3 * ds["qp_time"].sel(loop=loop).values[ran]
            assert f"mean {ms.mean():.3g} ms, p99 {np.percentile(ms, 99):.3g} ms" in label


def test_atomic_write_leaves_nothing_after_a_failure(
    with_ca: xr.Dataset, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    target = tmp_path / "fig.png"
    target.write_bytes(b"previous figure")

    def broken_savefig(self: Figure, fname: Any, **kwargs: Any) -> None:
        fname.write(b"\x89PNG partial")
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken_savefig)
    with pytest.raises(OSError, match="disk full"):
        plots.pair_distances(with_ca, with_ca, target)
    assert target.read_bytes() == b"previous figure"
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]
    with pytest.raises(OSError, match="disk full"):
        plots.formation_errors({"a": with_ca}, tmp_path / "new.png")
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]


def test_invalid_arguments_are_rejected_with_their_name(
    runs: dict[str, xr.Dataset], with_ca: xr.Dataset, tmp_path: Path
) -> None:
    out = tmp_path / "f.png"
    with pytest.raises(ValueError, match="variable"):
        plots.state_comparison(runs, "tau", 0, out)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="component"):
        plots.state_comparison(runs, "eta", 5, out)
    with pytest.raises(ValueError, match="auv: expected one of"):
        plots.forces(runs, out, auv=7)
    with pytest.raises(ValueError, match="runs"):
        plots.formation_errors({}, out)
    with pytest.raises(ValueError, match=r"ds_with.*eta_ref"):
        plots.trajectories_3d_collision(with_ca, with_ca.drop_vars("eta_ref"), out)
    with pytest.raises(ValueError, match="settling_band"):
        plots.observer_errors(with_ca, out, settling_band=1.5)
    with pytest.raises(ValueError, match="zoom"):
        plots.observer_errors(with_ca, out, zoom=-1.0)
    assert not out.exists()
