"""Run a sweep (:mod:`auvdmpc.config.sweep`) on Dask distributed, restartably.

Every run is an independent task. The worker that runs it writes ``DIR/runs/<id>/``
itself (``run.json``, ``metrics.json`` and, with ``keep_results``, ``result.nc``; or
``failed.json`` when the run raised): into a private temporary folder first, then renamed
into place, so a run folder either is complete or does not exist, and finished work
survives a crash of the client, of a worker or of the machine. Starting the same sweep again
skips every run whose folder exists. A run that raises is recorded with its exception type,
message and traceback and never stops the others; a run that kills its worker is retried by
Dask on another worker (``distributed.scheduler.allowed-failures``) and recorded as failed
only when it keeps doing so.

A run's result depends only on its scenario (the plan fixes its seed), never on which worker
runs it or how many there are: workers run one task at a time with numba and BLAS limited to
one thread (:data:`WORKER_ENV`), so every metric except the wall-clock timings
(:data:`TIMING_METRICS`) is identical on 1 or 100 workers. When every task is done the
summary (``summary.parquet``, ``summary.csv``, ``summary.html``) is rebuilt from the run
folders alone.
"""

from __future__ import annotations

import io
import json
import logging
import os
import shutil
import signal
import tempfile
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from auvdmpc.config import scenario_from_mapping, scenario_to_dict, with_overrides
from auvdmpc.config.sweep import COLLISION_PATH, PlannedRun, Sweep, sweep_to_yaml
from auvdmpc.results import atomic_write_bytes, atomic_write_text, write_dataset, write_json

#: Metrics that measure wall-clock time: the only ones that differ between two executions of
#: the same run (docs/metrics.md).
TIMING_METRICS = frozenset(
    {
        "wall_time_s",
        "controller_time_s",
        "plant_time_s",
        "observer_time_s",
        "logging_time_s",
        "qp_time_mean_s",
        "qp_time_median_s",
        "qp_time_p99_s",
        "qp_time_total_s",
    }
)

#: Environment of every local worker process: one thread for numba and the BLAS libraries,
#: so a worker uses one core and results do not depend on thread scheduling.
WORKER_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}

#: Retries of a task that raised outside the run itself (e.g. a full disk while writing).
TASK_RETRIES = 2

#: Tasks kept submitted per worker thread (the rest wait on the client, so a sweep of
#: 100 000 runs does not hold 100 000 task specifications on the scheduler).
TASKS_PER_THREAD = 4

#: Fewest tasks kept submitted, so workers that join later find work at once.
MIN_SUBMITTED = 16

#: Relative tolerance of a bound (docs/decisions.md "Bounds": 1e-6 relative, no more).
BOUND_RELATIVE_TOLERANCE = 1e-6

#: Folder of the run folders inside the sweep's output folder.
RUNS_FOLDER = "runs"

_TMP_SUFFIX = ".tmp"

ProgressCallback = Callable[[int, int], None]


class SweepError(RuntimeError):
    """The sweep cannot go on (e.g. the output folder is not visible from the workers)."""


@dataclass(frozen=True)
class SweepOutcome:
    """What a call to :func:`run_sweep` did, and where the summary is."""

    directory: Path
    planned: int
    """Runs in the plan."""
    skipped: int
    """Runs already finished before this call (not run again)."""
    executed: int
    """Runs executed by this call."""
    ok: int
    """Runs that reached their duration."""
    incomplete: int
    """Runs that stopped early (diverged); they have results and metrics."""
    failed: int
    """Runs that raised; ``failed.json`` holds the reason."""
    missing: int
    """Planned runs without a folder (only after an interrupted call)."""
    wall_time_s: float
    summary_parquet: Path
    summary_csv: Path
    summary_html: Path


def _run_info(run: PlannedRun) -> dict[str, Any]:
    return {
        "run_id": run.run_id,
        "index": run.index,
        "grid_point": run.grid_point,
        "draw": run.draw,
        "scheme": run.scheme,
        "collision": run.collision,
        "seed": run.seed,
        "values": dict(run.values),
    }


def _failure(exc: BaseException) -> dict[str, str]:
    return {
        "error_type": type(exc).__name__,
        "reason": str(exc) or type(exc).__name__,
        "traceback": "".join(traceback.format_exception(exc)),
    }


def _publish(runs_dir: Path, run: PlannedRun, fill: Callable[[Path], str]) -> str:
    """Fill a private temporary folder with ``fill``, then rename it to ``runs/<id>``.

    Returns the status ``fill`` returned, or the status of the folder already in place
    when another execution of the same run finished first (both are identical).
    """
    final = runs_dir / run.run_id
    tmp = Path(tempfile.mkdtemp(prefix=f".{run.run_id}.", suffix=_TMP_SUFFIX, dir=runs_dir))
    try:
        write_json(tmp / "run.json", _run_info(run))
        status = fill(tmp)
        tmp.chmod(0o755)  # mkdtemp makes it private; a published run folder is readable
        try:
            os.rename(tmp, final)
        except OSError:
            existing = run_status(final)
            if existing is None:
                raise
            return existing
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return status


def run_status(run_dir: Path) -> str | None:
    """``ok``, ``incomplete`` or ``failed`` for a finished run folder, else ``None``."""
    metrics = run_dir / "metrics.json"
    if metrics.is_file():
        complete = json.loads(metrics.read_text(encoding="utf-8")).get("complete", False)
        return "ok" if complete else "incomplete"
    if (run_dir / "failed.json").is_file():
        return "failed"
    return None


def execute_run(
    base: Mapping[str, Any], run: PlannedRun, runs_dir: str, keep_results: bool
) -> dict[str, str]:
    """Run one planned run and write its folder (the task each Dask worker executes).

    Parameters
    ----------
    base
        The sweep's base scenario as a mapping (``scenario_to_dict``).
    run
        The run: its overrides of the base (seed, scheme, varied values).
    runs_dir
        Absolute path of ``DIR/runs`` (on a file system every worker sees).
    keep_results
        Also write ``result.nc``.

    Returns
    -------
    dict
        ``run_id`` and ``status`` (``ok``, ``incomplete`` or ``failed``). An exception of the
        run itself is not raised: it is written to ``failed.json``.
    """
    folder = Path(runs_dir)
    done = run_status(folder / run.run_id)
    if done is not None:  # a retry of a task whose first execution had finished writing
        return {"run_id": run.run_id, "status": done}

    def fill(tmp: Path) -> str:
        from auvdmpc.experiments.runner import simulate

        try:
            scenario = with_overrides(scenario_from_mapping(base), run.overrides())
            result = simulate(scenario)
        except Exception as exc:  # recorded, never raised: one bad run must not stop a sweep
            write_json(tmp / "failed.json", {"run_id": run.run_id, **_failure(exc)})
            return "failed"
        if keep_results:
            write_dataset(tmp / "result.nc", result.dataset)
        write_json(tmp / "metrics.json", result.metrics)
        return "ok" if result.complete else "incomplete"

    return {"run_id": run.run_id, "status": _publish(folder, run, fill)}


def _record_failure(runs_dir: Path, run: PlannedRun, exc: BaseException) -> None:
    """Write ``failed.json`` from the client for a task that Dask gave up on."""

    from distributed import KilledWorker

    def fill(tmp: Path) -> str:
        failure = _failure(exc)
        if isinstance(exc, KilledWorker):
            failure["reason"] = (
                f"every worker that ran it died ({exc}); the run may exhaust memory or crash "
                "the interpreter"
            )
        write_json(tmp / "failed.json", {"run_id": run.run_id, **failure})
        return "failed"

    _publish(runs_dir, run, fill)


def _prepare(sweep: Sweep, out: Path, retry_failed: bool) -> tuple[Path, list[PlannedRun]]:
    """Create ``DIR/runs``, write ``DIR/sweep.yaml``, clean leftovers; the runs still to do."""
    runs_dir = out / RUNS_FOLDER
    runs_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "sweep.yaml", sweep_to_yaml(sweep))
    _remove_temporary_folders(runs_dir)
    pending: list[PlannedRun] = []
    for run in sweep.runs:
        folder = runs_dir / run.run_id
        status = run_status(folder)
        if status == "failed" and retry_failed:
            shutil.rmtree(folder)
            status = None
        elif status is None and folder.exists():
            shutil.rmtree(folder)  # not written by a run (runs publish whole folders)
        if status is None:
            pending.append(run)
    return runs_dir, pending


def _remove_temporary_folders(runs_dir: Path) -> None:
    """Folders a killed worker left half-written (one sweep per DIR at a time)."""
    for tmp in runs_dir.glob(f".*{_TMP_SUFFIX}"):
        shutil.rmtree(tmp, ignore_errors=True)


def dask_setup(worker: Any) -> None:
    """Dask preload hook of the local workers: they ignore SIGINT.

    Ctrl-C in a terminal reaches every process of the group; the client then cancels the
    runs and closes the cluster, and the workers would only print tracebacks of their own.

    Parameters
    ----------
    worker
        The ``distributed.Worker`` starting in this process (unused).
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def _dask_client(workers: int | None, scheduler: str | None, client: Any) -> Iterator[Any]:
    """The given client, a client of ``scheduler``, or a new LocalCluster of ``workers``."""
    from distributed import Client, LocalCluster

    if client is not None:
        yield client
        return
    if scheduler is not None:
        with Client(scheduler, timeout="30s") as remote:
            yield remote
        return
    with (
        LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            # no dashboard; the scheduler's HTTP endpoints on a free port, never a clash
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.ERROR,
            env=WORKER_ENV,
            preload=[__name__],  # runs dask_setup: Ctrl-C is the client's to handle
        ) as cluster,
        Client(cluster) as local,
    ):
        yield local


def _execute_on_dask(
    client: Any,
    sweep: Sweep,
    pending: list[PlannedRun],
    runs_dir: Path,
    progress: ProgressCallback | None,
    done: int,
) -> None:
    """Submit ``pending`` in a bounded window and collect results as they finish."""
    from distributed import as_completed

    base = scenario_to_dict(sweep.base)
    total = len(sweep.runs)
    queue = iter(pending)
    # a fresh key per call: a finished run of an earlier call on the same cluster (same run
    # id, another DIR) must be executed again, not served from the scheduler's memory
    call = uuid.uuid4().hex[:8]
    submitted: dict[str, tuple[Any, PlannedRun]] = {}
    finished = as_completed()

    def refill() -> None:
        window = max(MIN_SUBMITTED, TASKS_PER_THREAD * sum(client.nthreads().values()))
        while len(submitted) < window:
            run = next(queue, None)
            if run is None:
                return
            future = client.submit(
                execute_run,
                base,
                run,
                str(runs_dir),
                sweep.spec.keep_results,
                key=f"auvdmpc-run-{run.run_id}-{call}",
                retries=TASK_RETRIES,
                pure=False,
            )
            submitted[future.key] = (future, run)
            finished.add(future)

    refill()
    try:
        for future in finished:
            _, run = submitted.pop(future.key)
            try:
                future.result()
            except Exception as exc:  # the task errored after its retries, or KilledWorker
                _record_failure(runs_dir, run, exc)
            future.release()
            if not (runs_dir / run.run_id).is_dir():
                raise SweepError(
                    f"run {run.run_id} finished but {runs_dir / run.run_id} does not exist "
                    "here: --out must be a folder every worker sees at the same path (a "
                    "shared file system)"
                )
            done += 1
            if progress is not None:
                progress(done, total)
            refill()
    except BaseException:
        client.cancel([future for future, _ in submitted.values()])
        raise


def run_sweep(
    sweep: Sweep,
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    progress: ProgressCallback | None = None,
    retry_failed: bool = False,
) -> SweepOutcome:
    """Run every unfinished run of ``sweep`` on Dask distributed and write the summary.

    Parameters
    ----------
    sweep
        A validated sweep (:func:`auvdmpc.config.sweep.load_sweep`).
    out
        Output folder ``DIR``: ``DIR/runs/<id>/`` per run, ``DIR/sweep.yaml`` (the sweep with
        its base inline), ``DIR/summary.{parquet,csv,html}``.
    workers
        Worker processes of a new LocalCluster (default: the number of cores).
    scheduler
        Address of a running Dask scheduler (``tcp://host:8786``) instead of a LocalCluster.
    client
        An existing ``distributed.Client`` instead of either (it is left open).
    progress
        Called as ``progress(done, total)`` when the sweep starts and after every run.
    retry_failed
        Run again the runs recorded as failed (default: keep their ``failed.json``).

    Returns
    -------
    SweepOutcome
        Counts and the summary paths.

    Raises
    ------
    ValueError
        More than one of ``workers``, ``scheduler`` and ``client``, or ``workers < 1``.
    SweepError
        A finished run's folder is not visible from this process (no shared file system).
    """
    choices = {"workers": workers, "scheduler": scheduler, "client": client}
    given = [name for name, value in choices.items() if value is not None]
    if len(given) > 1:
        raise ValueError(f"{', '.join(given)}: expected at most one of them")
    if workers is not None and workers < 1:
        raise ValueError(f"workers: expected an integer >= 1, got {workers}")
    start = time.perf_counter()
    out_dir = Path(out).resolve()
    runs_dir, pending = _prepare(sweep, out_dir, retry_failed)
    skipped = len(sweep.runs) - len(pending)
    if progress is not None:
        progress(skipped, len(sweep.runs))
    if pending:
        with _dask_client(workers, scheduler, client) as dask_client:
            _execute_on_dask(dask_client, sweep, pending, runs_dir, progress, skipped)
    _remove_temporary_folders(runs_dir)
    return _finish(sweep, out_dir, skipped, len(pending), start)


def run_sweep_serial(
    sweep: Sweep,
    out: str | os.PathLike[str],
    *,
    progress: ProgressCallback | None = None,
    retry_failed: bool = False,
) -> SweepOutcome:
    """:func:`run_sweep` in this process, one run after the other (no Dask).

    The reference the parallel execution must reproduce, and a way to debug a run.
    """
    start = time.perf_counter()
    out_dir = Path(out).resolve()
    runs_dir, pending = _prepare(sweep, out_dir, retry_failed)
    skipped = len(sweep.runs) - len(pending)
    base = scenario_to_dict(sweep.base)
    if progress is not None:
        progress(skipped, len(sweep.runs))
    for done, run in enumerate(pending, skipped + 1):
        execute_run(base, run, str(runs_dir), sweep.spec.keep_results)
        if progress is not None:
            progress(done, len(sweep.runs))
    return _finish(sweep, out_dir, skipped, len(pending), start)


def _flatten(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in metrics.items():
        if isinstance(value, Mapping):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _typed_column(values: list[Any]) -> pd.Series:
    """One table column from its cells, with a type Parquet and CSV keep.

    Booleans and integers become nullable columns (a failed run has no metrics), numbers
    float columns (missing as NaN), text stays text, and anything else (vectors, mappings,
    mixed kinds) is written as JSON text.
    """
    kinds = {type(v) for v in values if v is not None}
    if kinds == {bool}:
        return pd.Series(pd.array(values, dtype="boolean"))
    if kinds == {int}:
        return pd.Series(pd.array(values, dtype="Int64"))
    if kinds <= {int, float}:
        return pd.Series([np.nan if v is None else float(v) for v in values], dtype=float)
    if kinds == {str}:
        return pd.Series(values, dtype=object)
    return pd.Series([None if v is None else json.dumps(v) for v in values], dtype=object)


def _violated(excess: Any, lower: tuple[float, ...], upper: tuple[float, ...]) -> bool | None:
    """Whether a bound-excess metric is above 1e-6 of the smallest bound magnitude.

    The metrics give the absolute excess over the whole run; the strictest reading of
    docs/decisions.md "Bounds" (1e-6 relative) scales it by the smallest bound.
    """
    if excess is None:
        return None
    magnitude = np.maximum(np.abs(np.asarray(lower)), np.abs(np.asarray(upper))).min()
    return bool(float(excess) > BOUND_RELATIVE_TOLERANCE * float(magnitude))


def summary_table(sweep: Sweep, out: str | os.PathLike[str]) -> pd.DataFrame:
    """One row per planned run, rebuilt from ``DIR/runs/*`` (docs/sweeps.md lists the columns).

    Columns: ``run_id``, ``index``, ``grid_point``, ``draw``, ``scheme``, ``collision``
    (when the sweep sets it), ``seed``, one per varied field path, ``status`` (``ok``,
    ``incomplete``, ``failed``, ``missing``), ``error_type`` and ``failure`` (failed runs),
    ``r_s_m``, ``collision_free`` (no pair ever closer than r_s), ``tau_bound_violated``,
    ``velocity_bound_violated`` (command bound (24), schemes a and b), then every metric of
    docs/metrics.md (``observers.<name>.<metric>`` flattened).
    """
    runs_dir = Path(out) / RUNS_FOLDER
    rows: list[dict[str, Any]] = []
    run_metrics: list[dict[str, Any]] = []
    metric_columns: dict[str, None] = {}
    for run in sweep.runs:
        scenario = with_overrides(sweep.base, run.overrides())
        row: dict[str, Any] = {
            "run_id": run.run_id,
            "index": run.index,
            "grid_point": run.grid_point,
            "draw": run.draw,
            "scheme": run.scheme,
        }
        if sweep.spec.collision is not None:
            row["collision"] = run.collision
        row["seed"] = run.seed
        row.update({path: value for path, value in run.values if path != "seed"})
        status = run_status(runs_dir / run.run_id)
        row["status"] = status or "missing"
        row["error_type"] = None
        row["failure"] = None
        row["r_s_m"] = scenario.outer.collision.r_s
        metrics: dict[str, Any] = {}
        if status == "failed":
            failure = json.loads((runs_dir / run.run_id / "failed.json").read_text("utf-8"))
            row["error_type"] = failure.get("error_type")
            row["failure"] = failure.get("reason")
        elif status is not None:
            raw = json.loads((runs_dir / run.run_id / "metrics.json").read_text("utf-8"))
            metrics = {k: v for k, v in _flatten(raw).items() if k != "scheme"}
        row["collision_free"] = None
        if metrics:
            distance = metrics.get("min_pair_distance_m")
            # null: no pair at all (one AUV), which cannot collide
            row["collision_free"] = distance is None or distance >= row["r_s_m"]
        inner, outer = scenario.inner, scenario.outer
        row["tau_bound_violated"] = _violated(
            metrics.get("max_tau_violation"), inner.tau_min, inner.tau_max
        )
        # scheme (c) bounds the realised velocity softly (docs/metrics.md): not a violation
        row["velocity_bound_violated"] = (
            _violated(metrics.get("max_velocity_violation"), outer.u_min, outer.u_max)
            if run.scheme != "c"
            else None
        )
        metric_columns.update(dict.fromkeys(metrics))
        rows.append(row)
        run_metrics.append(metrics)
    columns = [*rows[0], *metric_columns] if rows else []
    cells = [
        {**row, **{column: metrics.get(column) for column in metric_columns}}
        for row, metrics in zip(rows, run_metrics, strict=True)
    ]
    return pd.DataFrame(
        {column: _typed_column([cell.get(column) for cell in cells]) for column in columns}
    )


def write_summary(
    sweep: Sweep, out: str | os.PathLike[str]
) -> tuple[pd.DataFrame, Path, Path, Path]:
    """Rebuild ``summary.parquet``, ``summary.csv`` and ``summary.html`` from the run folders.

    Returns
    -------
    tuple
        The table and the three paths.
    """
    from auvdmpc.sweep_report import write_sweep_report

    out_dir = Path(out)
    table = summary_table(sweep, out_dir)
    buffer = io.BytesIO()
    table.to_parquet(buffer, index=False)
    parquet = atomic_write_bytes(out_dir / "summary.parquet", buffer.getvalue())
    csv = atomic_write_text(out_dir / "summary.csv", table.to_csv(index=False))
    varied = list(sweep.varied_paths)
    if sweep.spec.random is not None and sweep.spec.random.vary_seed:
        varied.append("seed (one per draw: initial states, model errors, noise)")
    if sweep.spec.collision is not None:
        varied.append(COLLISION_PATH)
    html = write_sweep_report(
        out_dir / "summary.html", table, name=sweep.name, varied=varied, grid=tuple(sweep.spec.grid)
    )
    return table, parquet, csv, html


def _finish(sweep: Sweep, out: Path, skipped: int, executed: int, start: float) -> SweepOutcome:
    table, parquet, csv, html = write_summary(sweep, out)
    counts = table["status"].value_counts()
    return SweepOutcome(
        directory=out,
        planned=len(sweep.runs),
        skipped=skipped,
        executed=executed,
        ok=int(counts.get("ok", 0)),
        incomplete=int(counts.get("incomplete", 0)),
        failed=int(counts.get("failed", 0)),
        missing=int(counts.get("missing", 0)),
        wall_time_s=time.perf_counter() - start,
        summary_parquet=parquet,
        summary_csv=csv,
        summary_html=html,
    )
