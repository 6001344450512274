"""The cold-start child of ``auvdmpc bench``: the paper run as the first thing a process does.

Run as ``python -m auvdmpc.experiments.bench_child DURATION [FORM]`` by
:func:`auvdmpc.experiments.bench.cold_start_run`; prints one JSON line with the time of its
imports, of the build and of the run (numba's cache loading or compilation included), and
its peak RSS. It imports only what a user's first run imports (no benchmark code).
"""

import time

START = time.perf_counter()

import json  # noqa: E402 - the imports are what is timed
import resource  # noqa: E402
import sys  # noqa: E402

from auvdmpc.config import builtin_scenario, with_overrides  # noqa: E402
from auvdmpc.sim.build import build_setup  # noqa: E402
from auvdmpc.sim.closed_loop import run_closed_loop  # noqa: E402

IMPORTED = time.perf_counter()


def main(duration: float, form: str | None = None) -> dict[str, object]:
    """Build and run the paper scenario for ``duration`` seconds (collision ``form``, None:
    the scenario's own); the timings as a dict."""
    overrides: dict[str, object] = {"duration": duration}
    if form is not None:
        overrides["outer.collision.form"] = form
    scenario = with_overrides(builtin_scenario("paper"), overrides)
    setup = build_setup(scenario)
    built = time.perf_counter()
    logs = run_closed_loop(setup)
    done = time.perf_counter()
    return {
        "import_s": IMPORTED - START,
        "build_s": built - IMPORTED,
        "run_s": done - built,
        "in_process_s": done - START,
        "loop_wall_s": logs.wall_time,
        "complete": logs.complete,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


if __name__ == "__main__":
    print(json.dumps(main(float(sys.argv[1]), sys.argv[2] if len(sys.argv) > 2 else None)))
