"""``auvdmpc report``: figures and a self-contained report of any result folders.

:func:`report_results` reads one or more result folders (``result.nc`` and
``metrics.json``, as ``auvdmpc run`` or :func:`auvdmpc.write_run` writes them), draws the
figures that fit any run (:func:`auvdmpc.plots.run_figures`, the figure code of
``auvdmpc reproduce``) into ``OUT/figures/`` and writes ``OUT/report.md`` and
``OUT/report.html`` (:func:`auvdmpc.report.write_report`) with the runs side by side.

Like the rest of layer 5 (docs/architecture.md) it reads results only, never a controller.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import xarray as xr

from auvdmpc import plots
from auvdmpc.report import ReportInputs, RunArtifacts, write_report
from auvdmpc.results import load_result


class NotAResultError(ValueError):
    """A folder given as a result folder is missing or holds no readable result."""


def load_result_folder(folder: str | Path) -> tuple[xr.Dataset, dict[str, Any]]:
    """``result.nc`` and ``metrics.json`` of ``folder``, or :class:`NotAResultError`.

    The message names the folder and what is missing, on one line.
    """
    path = Path(folder)
    if not path.is_dir():
        raise NotAResultError(f"result folder {str(path)!r}: not a directory")
    missing = [name for name in ("result.nc", "metrics.json") if not (path / name).is_file()]
    if missing:
        raise NotAResultError(
            f"result folder {str(path)!r}: no {' and no '.join(missing)}; expected the "
            "output of 'auvdmpc run' (result.nc and metrics.json)"
        )
    try:
        ds, metrics = load_result(path)
    except (OSError, ValueError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise NotAResultError(f"result folder {str(path)!r}: cannot read it ({reason})") from None
    if "eta" not in ds or "auv" not in ds.dims or not isinstance(metrics, dict):
        raise NotAResultError(
            f"result folder {str(path)!r}: result.nc is not an auvdmpc result "
            "(no 'eta' over 'auv'; docs/results.md)"
        )
    return ds, metrics


def _labels(folders: Sequence[Path]) -> list[str]:
    """Folder names, or their paths where two names coincide."""
    names = [folder.resolve().name or str(folder) for folder in folders]
    return [
        name if names.count(name) == 1 else str(folder)
        for name, folder in zip(names, folders, strict=True)
    ]


def _link(target: Path, out: Path) -> str:
    """``target`` relative to the report folder, in POSIX form (may start with ``..``)."""
    return Path(os.path.relpath(target.resolve(), out.resolve())).as_posix()


def _scenario_text(runs: Mapping[str, xr.Dataset]) -> str:
    """The scenario of every run as YAML (once if they are all the same)."""
    texts = {label: str(ds.attrs.get("scenario", "")) for label, ds in runs.items()}
    if len(set(texts.values())) == 1:
        return next(iter(texts.values()))
    return "\n".join(
        f"# --- scenario of {label}\n{text.rstrip()}\n" for label, text in texts.items()
    )


def _observer_rows(metrics: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per run and observer (docs/metrics.md ``observers.<name>.*``)."""
    return [
        {
            "run": label,
            "observer": name,
            "settling [s]": row.get("settling_time_s"),
            "RMS e2 [N]": row.get("rms_e2"),
            "chattering [N/s]": row.get("chattering_per_s"),
        }
        for label, m in metrics.items()
        for name, row in (m.get("observers") or {}).items()
    ]


def report_results(folders: Sequence[str | Path], out: str | Path | None = None) -> Path:
    """Figures, ``report.md`` and ``report.html`` of the runs in ``folders``, side by side.

    Parameters
    ----------
    folders
        Result folders (each with ``result.nc`` and ``metrics.json``), at least one.
    out
        Report folder (created); None: the result folder itself when there is one, else
        :class:`ValueError` (several folders need ``out``).

    Returns
    -------
    Path
        The report's HTML file.

    Raises
    ------
    NotAResultError
        A folder is missing or is not a result folder (nothing is written then).
    """
    paths = [Path(folder) for folder in folders]
    if not paths:
        raise ValueError("folders: expected at least one result folder, got none")
    if out is None and len(paths) > 1:
        raise ValueError(f"out: expected a report folder for {len(paths)} result folders")
    loaded = [load_result_folder(path) for path in paths]  # every folder checked first
    target = Path(out) if out is not None else paths[0]
    target.mkdir(parents=True, exist_ok=True)
    labels = _labels(paths)
    datasets = {label: ds for label, (ds, _) in zip(labels, loaded, strict=True)}
    metrics = {label: m for label, (_, m) in zip(labels, loaded, strict=True)}
    figures = plots.run_figures(datasets, target / "figures")
    runs = {
        f"run{n}": RunArtifacts(
            label=label,
            dataset=datasets[label],
            metrics=metrics[label],
            result_path=_link(path / "result.nc", target),
            metrics_path=_link(path / "metrics.json", target),
        )
        for n, (label, path) in enumerate(zip(labels, paths, strict=True))
    }
    inputs = ReportInputs(
        title=f"auvdmpc report: {', '.join(labels)}",
        scenario_yaml=_scenario_text(datasets),
        runs=runs,
        observer_table=_observer_rows(metrics),
        figures=[(title, path.relative_to(target).as_posix()) for title, path in figures],
        intro=f"{len(runs)} result folder(s) side by side, drawn with the figure code of "
        "'auvdmpc reproduce'. Metrics: docs/metrics.md; variables: docs/results.md.",
    )
    _md, html = write_report(target, inputs)
    return html
