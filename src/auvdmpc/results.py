"""The result of a run: an xarray Dataset (docs/results.md), written atomically.

Everything downstream (metrics, figures, reports, sweeps) reads only these files, never
live simulator objects.

Determinism: the NetCDF-4 files are written through h5netcdf without HDF5 object
timestamps, so writing the same Dataset twice gives the same bytes; the only run-to-run
differences are the wall times (``qp_time``, ``controller_time`` and the ``*_time``
attributes), which ``output.timings: false`` records as 0 (docs/results.md).

Large runs: :class:`ResultStream` receives the logs block by block and appends them to a
NetCDF file with unlimited ``time`` and ``period`` dimensions, so a run's memory does not
grow with its duration; its Dataset then reads that file lazily, and
:func:`write_dataset` copies the file instead of rewriting it.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import weakref
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5netcdf
import numpy as np
import xarray as xr
from numpy.typing import NDArray

ETA_COMPONENTS = "x y z theta psi"
NU_COMPONENTS = "u v w q r"
TAU_COMPONENTS = "X Y Z M N"
ETA_UNITS = "m m m rad rad"
NU_UNITS = "m/s m/s m/s rad/s rad/s"
TAU_UNITS = "N N N N*m N*m"

#: (dims, units, components, long_name) of every variable of the result Dataset.
VARIABLES: dict[str, tuple[tuple[str, ...], str, str, str]] = {
    "eta": (("time", "auv", "dof"), ETA_UNITS, ETA_COMPONENTS, "true pose (NED)"),
    "nu": (("time", "auv", "dof"), NU_UNITS, NU_COMPONENTS, "true body velocity"),
    "tau": (("time", "auv", "dof"), TAU_UNITS, TAU_COMPONENTS, "applied force and moment"),
    "tau_d": (("time", "auv", "dof"), TAU_UNITS, TAU_COMPONENTS, "compound disturbance, eq. (4)"),
    "tau_d_hat": (
        ("time", "auv", "dof"),
        TAU_UNITS,
        TAU_COMPONENTS,
        "disturbance estimate of the active observer",
    ),
    "tau_d_hat_all": (
        ("observer", "time", "auv", "dof"),
        TAU_UNITS,
        TAU_COMPONENTS,
        "disturbance estimate of every observer",
    ),
    "eta_ref": (("time", "dof"), ETA_UNITS, ETA_COMPONENTS, "virtual leader reference, eq. (66)"),
    "eta_des": (("time", "auv", "dof"), ETA_UNITS, ETA_COMPONENTS, "desired pose eta_r + r_if"),
    "v_cmd": (("time", "auv", "dof"), NU_UNITS, NU_COMPONENTS, "outer-loop velocity reference"),
    "qp_time": (("period", "auv", "loop"), "s", "", "time inside the QP solver"),
    "qp_iterations": (("period", "auv", "loop"), "1", "", "QP solver iterations"),
    "qp_status": (("period", "auv", "loop"), "1", "", "1 solved, 0 fallback, -1 not run"),
    "active_set": (("period", "auv", "loop"), "1", "", "active constraints at the solution"),
    "slack": (("period", "auv"), "m", "", "collision-avoidance slack used"),
    "controller_time": (("period", "auv"), "s", "", "wall time of the controller step"),
    "n_ca_constraints": (("period", "auv"), "1", "", "collision-avoidance rows in the QP"),
    "stale_neighbours": (
        ("period", "auv"),
        "1",
        "",
        "graph neighbours whose plan was missing, stopped or older than one period",
    ),
    "plan_age": (
        ("period", "auv"),
        "1",
        "",
        "age in periods of the oldest neighbour or proximity plan used (1 without faults)",
    ),
    "leader_age": (
        ("period", "auv"),
        "1",
        "",
        "age in periods of the leader plan used (0 fresh, -1 none)",
    ),
    "position_fix_age": (
        ("period", "auv"),
        "1",
        "",
        "periods since the last position fix (0 unless in a sensor dropout)",
    ),
    "safety_backup": (
        ("period", "auv"),
        "1",
        "",
        "safety action (docs/safety.md): 0 robust rows held, 1 best effort, 2 braking",
    ),
    "tube_error": (
        ("period", "auv"),
        "m",
        "",
        "||p(k) - y(k|k-1)||: distance of the position from the own previous plan (NaN: none)",
    ),
    "broadcast_breach": (
        ("period", "auv"),
        "m",
        "",
        "largest excess of the plan over the broadcast commitment's box (0 kept, NaN none)",
    ),
    "plan": (
        ("period", "auv", "lead", "dof"),
        ETA_UNITS,
        ETA_COMPONENTS,
        "plan y(k+l|k), l = 1..Np, the vehicle computed and broadcast at the period (NaN: "
        "none; output.plans)",
    ),
    "tau_cmd": (
        ("time", "auv", "dof"),
        TAU_UNITS,
        TAU_COMPONENTS,
        "force commanded by the controller (present with actuator faults)",
    ),
    # present with a comm section other than the default (docs/communication.md)
    "bytes_sent": (
        ("period", "auv"),
        "byte",
        "",
        "bytes this vehicle put on the wire in the period, headers included",
    ),
    "messages_sent": (("period", "auv"), "1", "", "plan messages (packets) sent"),
    "messages_received": (("period", "auv"), "1", "", "plan messages decoded by this vehicle"),
    "messages_lost": (
        ("period", "auv"),
        "1",
        "",
        "packets lost at this vehicle (link loss, collision, half-duplex)",
    ),
    "messages_corrupt": (
        ("period", "auv"),
        "1",
        "",
        "frames dropped by this vehicle's decoder (checksum, length, version)",
    ),
    # present with a navigation section (docs/navigation.md)
    "eta_hat": (("time", "auv", "dof"), ETA_UNITS, ETA_COMPONENTS, "navigation estimate of eta"),
    "nu_hat": (("time", "auv", "dof"), NU_UNITS, NU_COMPONENTS, "navigation estimate of nu"),
    "eta_hat_std": (
        ("time", "auv", "dof"),
        ETA_UNITS,
        ETA_COMPONENTS,
        "standard deviation of eta_hat",
    ),
    "nu_hat_std": (("time", "auv", "dof"), NU_UNITS, NU_COMPONENTS, "standard deviation of nu_hat"),
    "nav_nees": (
        ("period", "auv"),
        "1",
        "",
        "NEES of [eta_hat, nu_hat] against the truth (10 dof)",
    ),
    "position_bound": (
        ("period", "auv"),
        "m",
        "",
        "position bound the vehicle reports (k sqrt(tr P_pos))",
    ),
}

#: Variables and attributes that hold wall times (the only run-to-run differences).
TIMING_VARIABLES = ("qp_time", "controller_time")
TIMING_ATTRIBUTES = ("wall_time", "plant_time", "observer_time", "logging_time")

#: Streamed Datasets (by id) and the temporary file each reads (see :class:`ResultStream`).
_STREAMED: dict[int, Path] = {}


def make_dataset(
    *,
    time: NDArray[np.float64],
    period: NDArray[np.float64],
    n_auv: int,
    observers: list[str],
    arrays: Mapping[str, NDArray[Any]],
    attrs: Mapping[str, Any],
) -> xr.Dataset:
    """Assemble the result Dataset of docs/results.md from preallocated log arrays."""
    coords = {
        "time": ("time", np.asarray(time, dtype=float), {"units": "s"}),
        "period": ("period", np.asarray(period, dtype=float), {"units": "s"}),
        "auv": ("auv", np.arange(1, n_auv + 1)),
        "dof": ("dof", np.arange(5)),
        "observer": ("observer", np.asarray(observers, dtype=str)),
        "loop": ("loop", np.asarray(["outer", "inner"])),
    }
    if "plan" in arrays:  # lead l of y(k+l|k)
        coords["lead"] = ("lead", np.arange(1, arrays["plan"].shape[2] + 1))
    data_vars = {}
    for name, arr in arrays.items():
        dims, units, components, long_name = VARIABLES[name]
        data_vars[name] = (
            dims,
            arr,
            {"units": units, "components": components, "long_name": long_name},
        )
    ds = xr.Dataset(data_vars=data_vars, coords=coords)
    ds.attrs.update({k: _attr_value(v) for k, v in attrs.items()})
    return ds


def _attr_value(v: Any) -> Any:
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, np.ndarray):
        return v.astype(float)
    if isinstance(v, list | tuple):
        return np.asarray(v, dtype=float)
    return v


def _atomic_target(path: Path) -> tuple[int, str]:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    # mkstemp creates the file 0600; results are ordinary files, so honour the umask
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    return fd, tmp


def atomic_write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same directory."""
    fd, tmp = _atomic_target(path)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: Path, text: str) -> Path:
    """Atomic text write (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _finite_or_none(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_or_none(v) for v in obj]
    return obj


def write_json(path: Path, obj: Mapping[str, Any]) -> Path:
    """Atomic JSON write; NaN and inf become null (JSON has no such numbers)."""
    clean = json.loads(json.dumps(obj, default=_json_default))
    text = json.dumps(_finite_or_none(clean), indent=2, sort_keys=False, allow_nan=False)
    return atomic_write_text(path, text + "\n")


def _encoding(ds: xr.Dataset, chunk_rows: int | None = None) -> dict[str, dict[str, Any]]:
    """Compression (and, for streaming, chunks along time/period) of every numeric variable."""
    encoding: dict[str, dict[str, Any]] = {}
    for name, var in ds.data_vars.items():
        if var.dtype.kind not in "fiu":
            continue
        enc: dict[str, Any] = {"zlib": True, "complevel": 4}
        if chunk_rows is not None:
            enc["chunksizes"] = tuple(
                max(1, chunk_rows) if dim in ("time", "period") else max(1, size)
                for dim, size in zip(var.dims, var.shape, strict=True)
            )
        encoding[str(name)] = enc
    return encoding


def write_dataset(path: Path, ds: xr.Dataset) -> Path:
    """Save ``ds`` as NetCDF-4 (h5netcdf, compressed) atomically.

    A Dataset returned by :meth:`ResultStream.finish` is written by copying the file it
    reads (the same content, without loading it into memory).
    """
    fd, tmp = _atomic_target(path)
    os.close(fd)
    try:
        source = _STREAMED.get(id(ds))
        if source is not None:
            shutil.copyfile(source, tmp)
        else:
            ds.to_netcdf(tmp, engine="h5netcdf", encoding=_encoding(ds), invalid_netcdf=False)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _forget_stream(key: int, directory: Path) -> None:
    _STREAMED.pop(key, None)
    shutil.rmtree(directory, ignore_errors=True)


class ResultStream:
    """A run's logs appended block by block to a temporary NetCDF-4 file.

    Implements the closed loop's ``LogSink``: :meth:`append` receives each block of
    ``block_periods`` controller periods (the logged samples and the per-period arrays of
    docs/results.md); :meth:`finish` writes the attributes and returns the Dataset, read
    lazily from the file. The file is removed when that Dataset is garbage collected; write
    it with :func:`write_dataset` (``auvdmpc.write_run``) before that.

    Parameters
    ----------
    n_auv
        Number of vehicles.
    observers
        Observer names (the ``observer`` coordinate).
    block_periods
        Controller periods per block, >= 1.
    """

    def __init__(self, n_auv: int, observers: list[str], block_periods: int) -> None:
        if n_auv < 1:
            raise ValueError(f"n_auv: expected >= 1, got {n_auv}")
        if block_periods < 1:
            raise ValueError(f"block_periods: expected >= 1, got {block_periods}")
        self.n_auv = n_auv
        self.observers = list(observers)
        self.block_periods = int(block_periods)
        self._directory = Path(tempfile.mkdtemp(prefix="auvdmpc-stream-"))
        self.path = self._directory / "result.nc"
        self._started = False
        self._finished = False
        self._file: h5netcdf.File | None = None
        # an unfinished stream (a run that raised) removes its file when dropped
        self._cleanup = weakref.finalize(self, shutil.rmtree, self._directory, True)

    def append(
        self,
        time: NDArray[np.float64],
        period: NDArray[np.float64],
        arrays: Mapping[str, NDArray[Any]],
    ) -> None:
        """Append one block: samples at ``time``, periods starting at ``period``."""
        if self._finished:
            raise ValueError("append: the stream is finished")
        if not self._started:
            block = make_dataset(
                time=time,
                period=period,
                n_auv=self.n_auv,
                observers=self.observers,
                arrays=arrays,
                attrs={},
            )
            rows = max(int(time.size), int(period.size), 1)
            block.to_netcdf(
                self.path,
                engine="h5netcdf",
                encoding=_encoding(block, chunk_rows=rows),
                unlimited_dims=("time", "period"),
                invalid_netcdf=False,
            )
            self._started = True
            return
        if self._file is None:
            self._file = h5netcdf.File(self.path, "a")
        f = self._file
        starts = {}
        for dim, values in (("time", time), ("period", period)):
            start = int(f.dimensions[dim].size)
            starts[dim] = start
            f.resize_dimension(dim, start + int(values.size))
            f.variables[dim][start:] = values
        for name, arr in arrays.items():
            var = f.variables[name]
            index = tuple(
                slice(starts[dim], None) if dim in starts else slice(None) for dim in var.dimensions
            )
            var[index] = arr

    def finish(self, attrs: Mapping[str, Any]) -> xr.Dataset:
        """Write the global attributes; return the whole run's Dataset (read lazily)."""
        if not self._started:
            raise ValueError("finish: nothing was appended")
        if self._file is None:
            self._file = h5netcdf.File(self.path, "a")
        for key, value in attrs.items():
            self._file.attrs[key] = _attr_value(value)
        self._file.close()
        self._file = None
        self._finished = True
        self._cleanup.detach()
        ds = xr.open_dataset(self.path, engine="h5netcdf")
        ds_id = id(ds)
        _STREAMED[ds_id] = self.path
        weakref.finalize(ds, _forget_stream, ds_id, self._directory)
        return ds


def load_result(directory: str | Path) -> tuple[xr.Dataset, dict[str, Any]]:
    """Read ``result.nc`` and ``metrics.json`` of a run directory (loaded into memory)."""
    directory = Path(directory)
    with xr.open_dataset(directory / "result.nc", engine="h5netcdf") as ds:
        loaded = ds.load()
    metrics = json.loads((directory / "metrics.json").read_text(encoding="utf-8"))
    return loaded, metrics
