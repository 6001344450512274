"""Cost of the link model in the closed loop (docs/communication.md "Speed").

Runs the closed loop of one scenario (600 s, seed 0) with today's exchange, then with the
link settings below, alternately, ``--repeat`` times in one process (compiled code warm),
and prints the best wall and CPU time of each and the ratio to today's:

    python benchmarks/comm_speed.py --repeat 3

With ``--examples`` the cases are the shipped link examples instead (examples/comm: their
own scenario, the broadcast commitment and the mission continuation included) against the
paper scenario on today's exchange, all with the robust rows; "link" is again the link
model's own time, the rest of the difference the controllers' (docs/communication.md
"Speed").
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from auvdmpc.comm.channel import AcousticSettings, ChannelKind
from auvdmpc.comm.exchange import CommExchange, CommSettings
from auvdmpc.comm.trigger import TriggerSettings
from auvdmpc.config import Scenario, builtin_scenario, load_scenario
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import run_closed_loop

CASES: dict[str, CommSettings | None] = {
    "today's exchange": None,
    "ideal, periodic, CommExchange": CommSettings(),
    "acoustic 500 bit/s": CommSettings(
        kind=ChannelKind.ACOUSTIC, acoustic=AcousticSettings(bit_rate=500.0)
    ),
    "acoustic 80 bit/s": CommSettings(
        kind=ChannelKind.ACOUSTIC, acoustic=AcousticSettings(bit_rate=80.0)
    ),
    "ideal, event-triggered 0.3 m": CommSettings(
        trigger=TriggerSettings(threshold=0.3, max_silence=10)
    ),
}
REFERENCE = "today's exchange"
EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "comm"


def one(scenario: Any, comm: CommSettings | None) -> tuple[float, float, float]:
    """Wall and CPU time of one closed loop (the build excluded), and the CPU time spent
    in the link model itself (``CommExchange.post`` and ``proximity_candidates``)."""
    inside = [0.0]
    setup = build_setup(scenario)
    setup.record_timings = False
    if comm is not None:
        old = setup.exchange
        setup.exchange = CommExchange(
            old.n_auv, old.adjacency, comm, setup.controller_period, setup.horizon
        )
    ex = setup.exchange
    if isinstance(ex, CommExchange):
        advance = setup.plant.advance

        def advance_and_observe(*a: Any, **kw: Any) -> Any:
            out = advance(*a, **kw)
            ex.observe(a[6][-1])
            return out

        setup.plant.advance = advance_and_observe
        for name in ("post", "proximity_candidates"):
            setattr(ex, name, _timed(getattr(ex, name), inside))
    w0, c0 = time.perf_counter(), time.process_time()
    run_closed_loop(setup)
    return time.perf_counter() - w0, time.process_time() - c0, inside[0]


def _timed(method: Any, total: list[float]) -> Any:
    def call(*a: Any) -> Any:
        t0 = time.process_time()
        out = method(*a)
        total[0] += time.process_time() - t0
        return out

    return call


def _cases(scenario: Scenario, examples: bool) -> dict[str, tuple[Scenario, CommSettings | None]]:
    """Name -> (scenario, link settings to swap in) of every timed case."""
    if not examples:
        return {name: (scenario, comm) for name, comm in CASES.items()}
    shipped = {
        path.name: load_scenario(path).model_copy(update={"duration": scenario.duration})
        for path in sorted(EXAMPLES.glob("*.yaml"))
    }
    return {REFERENCE: (scenario, None)} | {name: (s, None) for name, s in shipped.items()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument(
        "--examples", action="store_true", help="time the shipped examples/comm files instead"
    )
    args = p.parse_args(argv)
    scenario = (
        load_scenario(args.scenario)
        if args.scenario.endswith(".yaml")
        else builtin_scenario(args.scenario)
    )
    cases = _cases(scenario, args.examples)
    best: dict[str, tuple[float, float, float]] = {}
    for case, comm in cases.values():  # warm every compiled path once
        one(case.model_copy(update={"duration": 20.0}), comm)
    for _ in range(args.repeat):
        for name, (case, comm) in cases.items():
            w, c, m = one(case, comm)
            bw, bc, bm = best.get(name, (float("inf"), float("inf"), float("inf")))
            best[name] = (min(bw, w), min(bc, c), min(bm, m))
    w_ref, c_ref, _ = best[REFERENCE]
    print(f"{'case':32s} {'wall s':>7s} {'ratio':>6s} {'cpu s':>7s} {'ratio':>6s} {'link s':>7s}")
    for name, (w, c, m) in best.items():
        print(
            f"{name:32s} {w:7.3f} {w / w_ref:6.2f} {c:7.3f} {c / c_ref:6.2f} {m:7.3f} "
            f"({m / c_ref:.0%} of today's loop)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
