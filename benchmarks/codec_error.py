"""Reconstruction error and size of the plan codec on recorded plans (docs/communication.md).

python benchmarks/record_plans.py plans.npz --seeds 0 1 2 --duration 200
python benchmarks/codec_error.py plans.npz
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from auvdmpc.comm.codec import CodecSettings, DecodedPlan, PlanCodec

#: Layouts compared (docs/communication.md "Codec").
LAYOUTS = {
    "default": CodecSettings(),
    "wide": CodecSettings(
        position_bits=(11, 8, 7, 5, 4, 3), angle_bits=(6, 4), anchor_bits=20, anchor_angle_bits=10
    ),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plans", type=Path)
    parser.add_argument("--layout", choices=sorted(LAYOUTS), default="default")
    args = parser.parse_args(argv)
    data = np.load(args.plans)
    plans = data["plans"]
    stamps = data["ids"][:, 2]
    codec = PlanCodec(plans.shape[1], LAYOUTS[args.layout])
    pos = np.empty(len(plans))
    ang = np.empty(len(plans))
    bound = np.empty(len(plans))
    t0 = time.perf_counter()
    for n, y in enumerate(plans):
        got = codec.decode(codec.encode(0, n, y))
        assert isinstance(got, DecodedPlan)
        pos[n] = np.linalg.norm(got.y_plan[:, :3] - y[:, :3], axis=1).max()
        ang[n] = np.abs(np.angle(np.exp(1j * (got.y_plan[:, 3:] - y[:, 3:])))).max()
        bound[n] = got.bound
    per = (time.perf_counter() - t0) / len(plans)
    assert (pos <= bound).all()
    print(f"{len(plans)} plans of {plans.shape[1]} samples, {codec.frame_bytes} bytes per frame")
    for name, v, unit in (("position error", pos, "m"), ("attitude error", ang, "rad")):
        print(
            f"{name}: max {v.max():.4f} p99 {np.percentile(v, 99):.4f} "
            f"p50 {np.median(v):.4f} {unit}"
        )
    late = stamps >= 120
    print(
        f"position error from 60 s on: max {pos[late].max():.4f} m; above 3 cm before: "
        f"{int((pos[~late] > 0.03).sum())}, after: {int((pos[late] > 0.03).sum())}"
    )
    print(f"bound / error: max {np.max(bound / np.maximum(pos, 1e-12)):.3f}")
    print(f"encode + decode: {per * 1e6:.0f} us per plan")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
