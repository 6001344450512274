"""This checkout against another one, side by side: the paper run of every scheme, timed.

``python benchmarks/side_by_side.py OTHER [--repeats 7] [--duration 600] [--schemes abc]
[--scenario FILE]``

``OTHER`` is another checkout of auvdmpc with its own virtual environment (its
``.venv/bin/python`` is used) or a Python interpreter that imports it. Each repeat starts
one fresh process per interpreter, alternating which one goes first, so that both see the
same machine load; every process first runs each scheme for a few seconds (loads the
compiled kernels from numba's cache), then times :func:`auvdmpc.simulate` of the paper
scenario (or ``--scenario FILE``, for instance the paper scenario with
``outer.collision.form: midpoint`` against a checkout from before the robust default) once
per scheme: process CPU time (``time.process_time``, what a shared machine
disturbs least) and wall time. The table gives the minimum and the median over the
repeats and the ratio this / other (BENCHMARKS.md "Side by side").
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

_CHILD = r"""
import json, sys, time
import auvdmpc
schemes, duration, warm = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
paper = auvdmpc.load_scenario(sys.argv[4]) if sys.argv[4] else auvdmpc.builtin_scenario("paper")
for scheme in schemes:
    auvdmpc.simulate(paper, scheme=scheme, duration=warm)
out = {"module": auvdmpc.__file__, "runs": {}}
for scheme in schemes:
    cpu, wall = time.process_time(), time.perf_counter()
    auvdmpc.simulate(paper, scheme=scheme, duration=duration)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    out["runs"][scheme] = {"cpu": cpu, "wall": wall}
print(json.dumps(out))
"""

_WARM_S = 5.0


def _interpreter(other: str) -> str:
    """The Python of ``other``: a checkout (its ``.venv``) or an interpreter itself."""
    path = Path(other)
    if path.is_dir():
        path = path / ".venv" / "bin" / "python"
    if not path.is_file():
        raise SystemExit(f"error: other={other!r} is neither a checkout with .venv nor a python")
    return str(path)


def _one_process(python: str, schemes: str, duration: float, scenario: str) -> dict[str, object]:
    env = dict(os.environ, PYTHONHASHSEED="0")
    done = subprocess.run(
        [python, "-c", _CHILD, schemes, str(duration), str(_WARM_S), scenario],
        capture_output=True,
        text=True,
        check=False,
        env=env,
        cwd=Path(python).parent,
    )
    if done.returncode != 0:
        raise SystemExit(f"error: {python} failed:\n{done.stderr[-2000:]}")
    result: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def _row(name: str, this: list[float], other: list[float]) -> str:
    lo_t, lo_o = min(this), min(other)
    med_t, med_o = statistics.median(this), statistics.median(other)
    return (
        f"| {name} | {lo_o:.3f} | {lo_t:.3f} | {lo_t / lo_o:.3f} "
        f"| {med_o:.3f} | {med_t:.3f} | {med_t / med_o:.3f} |"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("other", help="another checkout (with .venv) or its python")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--duration", type=float, default=600.0)
    parser.add_argument("--schemes", default="abc")
    parser.add_argument("--scenario", default="", help="a scenario file (default: paper)")
    parser.add_argument("--json", type=Path, help="also write every run here")
    args = parser.parse_args(argv)
    scenario = str(Path(args.scenario).resolve()) if args.scenario else ""
    pythons = {"other": _interpreter(args.other), "this": sys.executable}
    samples: dict[str, list[dict[str, object]]] = {"other": [], "this": []}
    for repeat in range(args.repeats):
        order = ("other", "this") if repeat % 2 == 0 else ("this", "other")
        for side in order:
            samples[side].append(_one_process(pythons[side], args.schemes, args.duration, scenario))
        print(f"repeat {repeat + 1}/{args.repeats} done", file=sys.stderr, flush=True)
    for side in ("other", "this"):
        print(f"{side}: {samples[side][0]['module']}")
    print(f"load average at the end: {os.getloadavg()}")
    print(
        "| scheme, time (s) | other min | this min | ratio | other median | this median | ratio |"
    )
    print("|---|---|---|---|---|---|---|")
    for scheme in args.schemes:
        for kind in ("cpu", "wall"):
            values = {
                side: [float(run["runs"][scheme][kind]) for run in samples[side]]  # type: ignore[index]
                for side in samples
            }
            print(_row(f"({scheme}) {kind}", values["this"], values["other"]))
    if args.json is not None:
        args.json.write_text(json.dumps(samples, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
