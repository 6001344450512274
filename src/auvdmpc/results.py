"""The result of a run: an xarray Dataset (docs/results.md), written atomically.

Everything downstream (metrics, figures, reports, sweeps) reads only these files, never
live simulator objects.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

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
    "stale_neighbours": (("period", "auv"), "1", "", "neighbour plans older than one period"),
}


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
    return tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)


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


def write_dataset(path: Path, ds: xr.Dataset) -> Path:
    """Save ``ds`` as NetCDF-4 (h5netcdf, compressed) atomically."""
    encoding = {
        name: {"zlib": True, "complevel": 4}
        for name, var in ds.data_vars.items()
        if var.dtype.kind in "fiu"
    }
    fd, tmp = _atomic_target(path)
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine="h5netcdf", encoding=encoding, invalid_netcdf=False)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_result(directory: str | Path) -> tuple[xr.Dataset, dict[str, Any]]:
    """Read ``result.nc`` and ``metrics.json`` of a run directory (loaded into memory)."""
    directory = Path(directory)
    with xr.open_dataset(directory / "result.nc", engine="h5netcdf") as ds:
        loaded = ds.load()
    metrics = json.loads((directory / "metrics.json").read_text(encoding="utf-8"))
    return loaded, metrics
