"""Two sets of ``auvdmpc bench`` results side by side: every timed median, and the ratio.

    python benchmarks/bench_compare.py --before a1.json a2.json --after b1.json b2.json

Each file is the JSON of one ``auvdmpc bench`` run (``--out``); a set is the runs of one
checkout taken in one sitting, alternating with the other set (ABBA). For every timed
figure the script takes each run's median (over its repeats), then the median over the
runs of the set, and prints after / before. Used for the speed criterion of BENCHMARKS.md
"Side by side" (the medians within 5 % of the commit before); nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

Figure = Callable[[Mapping[str, Any]], float]

SCHEMES = ("a", "b", "c")


def _figures(sample: Mapping[str, Any]) -> dict[str, Figure]:
    """The timed figures of a bench result, by name (the sections that were run)."""
    figures: dict[str, Figure] = {}
    for s in SCHEMES:
        for key in ("wall_s", "cpu_s", "controller_s", "plant_observer_s"):
            figures[f"schemes {s} {key}"] = lambda r, s=s, key=key: r["schemes"][s]["median"][key]
        for key in ("fast_period_s", "whole_qp_period_s"):
            figures[f"replay {s} {key}"] = lambda r, s=s, key=key: r["reference"][s][key]
    for index, row in enumerate(sample.get("scaling", {}).get("rows", [])):
        name = f"scaling N={row['n_auv']} controller_per_vehicle_period_s"
        figures[name] = lambda r, i=index: r["scaling"]["rows"][i][
            "controller_per_vehicle_period_s"
        ]
    for cache in ("cached", "empty_cache"):
        if cache in sample.get("cold_start", {}):
            figures[f"cold start {cache} process_s"] = lambda r, c=cache: r["cold_start"][c][
                "process_s"
            ]
    return figures


def compare(before: Sequence[Mapping[str, Any]], after: Sequence[Mapping[str, Any]]) -> str:
    """The table: every figure's median over each set and the ratio after / before."""
    lines = [f"{'figure':58s} {'before':>10s} {'after':>10s} {'after/before':>12s}"]
    lines.append("-" * len(lines[0]))
    for name, figure in _figures(before[0]).items():
        try:
            b = float(np.median([figure(r) for r in before]))
            a = float(np.median([figure(r) for r in after]))
        except KeyError:
            continue  # a section one side did not run
        lines.append(f"{name:58s} {b:10.4g} {a:10.4g} {a / b:12.3f}")
    loads = [r["load_start"][0] for r in (*before, *after)]
    lines.append(f"1-minute load at the starts: {min(loads):.2f} to {max(loads):.2f}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", nargs="+", type=Path, required=True, help="bench JSON files")
    parser.add_argument("--after", nargs="+", type=Path, required=True, help="bench JSON files")
    args = parser.parse_args(argv)
    before = [json.loads(p.read_text()) for p in args.before]
    after = [json.loads(p.read_text()) for p in args.after]
    print(compare(before, after))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
