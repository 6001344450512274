"""The acceptance numbers of a comm sweep (docs/communication.md "Keeping r_s by construction"),
read from every run's result.nc: distances and errors from the logged ``eta``, not from
metrics.json.

    auvdmpc sweep examples/sweeps/comm_80bps.yaml --out results/comm_80bps --workers 1
    python benchmarks/comm_guarantee.py results/comm_80bps --after 200

Prints one line per run (``--runs``) and a summary: runs below r_s, the closest pair, how
many settled (every vehicle below 0.5 m from some time to the end) and by when, the
largest formation error after ``--after`` seconds, the steady RMS error (second half),
broadcast-box breaches (vehicle-periods above 1 mm), the oldest plan used, the fleet's
busiest period on the wire.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import xarray as xr

from auvdmpc.metrics.run import BREACH_TOLERANCE, pair_distances, position_errors

#: m: the settling band of the acceptance criteria (docs/communication.md).
SETTLED = 0.5


def run_row(path: Path, after: float) -> dict[str, float]:
    """The numbers of one result.nc."""
    with xr.open_dataset(path) as ds:
        ds.load()
    t = ds["time"].values
    dist, _ = pair_distances(ds)
    err = position_errors(ds).max(axis=1)
    above = np.flatnonzero(err >= SETTLED)
    settled = float(t[0]) if above.size == 0 else (
        float(t[above[-1] + 1]) if above[-1] + 1 < t.size else math.nan
    )  # fmt: skip
    late = t >= after
    half = t >= t[-1] / 2
    breach = ds["broadcast_breach"].values if "broadcast_breach" in ds else np.zeros(1)
    period = float(ds.attrs["controller_period"])
    kept = breach[np.isfinite(breach)]
    return {
        "closest": float(dist.min()),
        "r_s": float(ds.attrs["r_s"]),
        "settled": settled,
        "late_error": float(err[late].max()) if late.any() else math.nan,
        "rms": float(np.sqrt(np.mean(position_errors(ds)[half] ** 2))),
        "breaches": float((kept > BREACH_TOLERANCE).sum()),
        "max_breach": float(kept.max()) if kept.size else 0.0,
        "oldest": float(ds["plan_age"].values.max()) if "plan_age" in ds else math.nan,
        # the fleet's bits on the wire per second, busiest period (from bytes_sent)
        "busiest": float(8.0 * ds["bytes_sent"].values.sum(axis=1).max() / period)
        if "bytes_sent" in ds
        else math.nan,
        "end": float(t[-1]),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("directory", type=Path, help="a sweep's --out directory")
    ap.add_argument("--after", type=float, default=200.0, help="s: the late error from here")
    ap.add_argument("--settle-by", type=float, default=60.0, help="s: settled-by count")
    ap.add_argument("--runs", action="store_true", help="one line per run too")
    args = ap.parse_args(argv)
    paths = sorted(args.directory.rglob("result.nc"))
    if not paths:
        print(f"error: no result.nc under {args.directory}")
        return 2
    rows = [(p, run_row(p, args.after)) for p in paths]
    if args.runs:
        for p, r in rows:
            print(
                f"{p.parent.name}: closest {r['closest']:.2f} m, settled {r['settled']:.1f} s, "
                f"error after {args.after:g} s {r['late_error']:.3f} m, RMS {r['rms']:.4f} m, "
                f"breaches {r['breaches']:.0f} (max {r['max_breach']:.2f} m), oldest "
                f"{r['oldest']:.0f}"
            )
    v = {key: np.array([r[key] for _, r in rows]) for key in rows[0][1]}
    settled = v["settled"][np.isfinite(v["settled"])]
    print(f"runs {len(rows)}, duration {v['end'].min():g}-{v['end'].max():g} s")
    print(f"below r_s {(v['closest'] < v['r_s']).sum()}, closest pair {v['closest'].min():.2f} m")
    by = (settled <= args.settle_by).sum()
    if settled.size:
        print(
            f"settled {settled.size} ({by} by {args.settle_by:g} s), median "
            f"{np.median(settled):.1f} s, max {settled.max():.1f} s"
        )
    else:
        print("settled 0")
    print(
        f"error after {args.after:g} s: max {np.nanmax(v['late_error']):.3f} m; steady RMS "
        f"median {np.median(v['rms']):.4f} m, max {v['rms'].max():.4f} m"
    )
    print(
        f"breaches per run median {np.median(v['breaches']):.0f}, max {v['breaches'].max():.0f}"
        f" (runs with any: {(v['breaches'] > 0).sum()}), largest {v['max_breach'].max():.2f} m;"
        f" oldest plan {np.nanmax(v['oldest']):.0f} periods"
    )
    print(f"busiest period, fleet: {np.nanmax(v['busiest']):.0f} bit/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
