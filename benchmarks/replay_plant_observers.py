"""The plant's and the observers' compiled kernels on the inputs of a real paper run.

Synthetic inputs flatter the observers: their estimation errors change sign rarely, so a
branch on that sign is always predicted (BENCHMARKS.md, item 15). This script runs the
paper scenario once, records every call of ``Plant.advance`` and ``ObserverBank.run``
(states, forces, measurements), and then times the two compiled kernels alone on those
recorded inputs, with the observers restarted from their recorded initial state:
microseconds per controller period (4 AUVs, 50 plant steps; 12 observers), best of
``--repeats`` passes over the whole run. For comparison it prints the closed loop's own
buckets of a second, unrecorded run, where the kernels run between the controllers and
their Python calls are included.

Run: ``python benchmarks/replay_plant_observers.py [--scheme a] [--duration 600]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import auvdmpc.observers.bank as bank_module
import auvdmpc.sim.plant as plant_module
from auvdmpc.config import builtin_scenario, with_overrides
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import run_closed_loop


def paper(scheme: str, duration: float) -> Any:
    """The paper scenario with ``scheme`` over ``duration`` seconds."""
    return with_overrides(builtin_scenario("paper"), {"scheme": scheme, "duration": duration})


def record(scheme: str, duration: float) -> dict[str, Any]:
    """Run the paper scenario once; return every plant and bank call's inputs."""
    calls: dict[str, Any] = {"plant": [], "bank": []}
    advance = plant_module.Plant.advance
    run_bank = bank_module.ObserverBank.run

    def recording_advance(self: Any, eta: Any, nu: Any, tau: Any, t0: float, n: int,
                          current: Any, *outs: Any) -> None:  # fmt: skip
        calls.setdefault("plant_object", self)
        calls["plant"].append((np.array(eta), np.array(nu), np.array(tau), t0, n))
        advance(self, eta, nu, tau, t0, n, current, *outs)

    def recording_run(self: Any, nu_seq: Any, eta_seq: Any, tau: Any, dt: float,
                      out: Any) -> None:  # fmt: skip
        calls.setdefault("bank_object", self)
        calls.setdefault("bank_states", self._states.copy())
        calls["bank"].append((nu_seq.copy(), eta_seq.copy(), tau.copy(), dt))
        run_bank(self, nu_seq, eta_seq, tau, dt, out)

    scenario = paper(scheme, duration)
    setattr(plant_module.Plant, "advance", recording_advance)  # noqa: B010
    setattr(bank_module.ObserverBank, "run", recording_run)  # noqa: B010
    try:
        run_closed_loop(build_setup(scenario))
    finally:
        setattr(plant_module.Plant, "advance", advance)  # noqa: B010
        setattr(bank_module.ObserverBank, "run", run_bank)  # noqa: B010
    return calls


def plant_pass(calls: dict[str, Any]) -> Callable[[], None]:
    """One pass of the plant kernel over every recorded period (no current in the paper)."""
    plant = calls["plant_object"]
    n_steps = calls["plant"][0][4]
    n_auv = calls["plant"][0][0].shape[0]
    outs = [np.empty((n_steps, n_auv, 5)) for _ in range(4)]
    no_current = np.zeros((n_steps + 1, 3))
    args = (plant._p_true, plant._p_nominal, plant._gain, plant._dt)

    def run() -> None:
        for eta, nu, tau, t0, n in calls["plant"]:
            plant_module._advance(*args, eta, nu, tau, t0, n, False, no_current, *outs)

    return run


def bank_pass(calls: dict[str, Any]) -> Callable[[], None]:
    """One pass of the bank kernel over every recorded period, from the recorded start."""
    bank = calls["bank_object"]
    nu_seq = calls["bank"][0][0]
    out = np.empty((bank.n_observers, *nu_seq.shape))
    forces = np.empty((int(bank._force_rows.max()) + 1, nu_seq.shape[0], 5))
    constants = (bank._kinds, bank._slots, bank._force_rows, bank._packed, bank._forms,
                 bank._gains, bank._exponents)  # fmt: skip

    def run() -> None:
        states = calls["bank_states"].copy()
        for nu, eta, tau, dt in calls["bank"]:
            bank_module._run_bank(*constants, states, nu, eta, tau, dt, forces, out)

    return run


def best_of(run: Callable[[], None], repeats: int) -> float:
    """Best wall time of ``repeats`` calls [s] (after one untimed call)."""
    run()
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return float(best)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scheme", default="a", choices=("a", "b", "c"))
    parser.add_argument("--duration", type=float, default=600.0, help="simulated time [s]")
    parser.add_argument("--repeats", type=int, default=7, help="timed passes (best is shown)")
    args = parser.parse_args()
    run_closed_loop(build_setup(paper(args.scheme, 5.0)))  # load the numba caches
    calls = record(args.scheme, args.duration)
    logs = run_closed_loop(build_setup(paper(args.scheme, args.duration)))
    periods = len(calls["plant"])
    plant_s = best_of(plant_pass(calls), args.repeats)
    bank_s = best_of(bank_pass(calls), args.repeats)
    print(f"scheme ({args.scheme}), {args.duration:g} s, {periods} periods")
    print(f"{'':28} {'us/period':>10} {'s/run':>8}")
    for name, seconds in (
        ("plant kernel, replayed", plant_s),
        ("observer bank, replayed", bank_s),
        ("plant, in the closed loop", logs.plant_time),
        ("observers, in the closed loop", logs.observer_time),
    ):
        print(f"{name:28} {seconds / periods * 1e6:>10.1f} {seconds:>8.4f}")
    print(f"closed loop wall time {logs.wall_time:.3f} s")


if __name__ == "__main__":
    main()
