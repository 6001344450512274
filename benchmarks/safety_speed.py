"""CPU time of the closed loop with and without the safety layer (BENCHMARKS.md "Safety layer").

Scheme (a) on the paper scenario (600 s), one warm run per form and repeat:

    python benchmarks/safety_speed.py --repeats 2
"""

from __future__ import annotations

import argparse
import time

from auvdmpc.config import builtin_scenario, with_overrides
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import run_closed_loop

FORMS = {
    "midpoint": {"outer.collision.form": "midpoint"},
    "robust": {},
    "robust, commitment 0": {"outer.collision.commitment": 0.0},
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args(argv)
    base = builtin_scenario("paper")
    # warm-up: compile every kernel of both forms
    for fields in FORMS.values():
        run_closed_loop(build_setup(with_overrides(base, {**fields, "duration": 5.0}), scheme="a"))
    for name, fields in FORMS.items():
        cpu = []
        for _ in range(args.repeats):
            setup = build_setup(with_overrides(base, fields), scheme="a")
            t0 = time.process_time()
            run_closed_loop(setup)
            cpu.append(time.process_time() - t0)
        best = min(cpu)
        print(f"{name:>22}: CPU {best:.2f} s, RTF {base.duration / best:.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
