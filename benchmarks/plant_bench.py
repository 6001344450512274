"""Throughput of the compiled plant (auvdmpc.sim.plant.Plant.advance).

Prints, for fleets of N = 4, 64 and 256 AUVs, how many RK4 plant steps per second the
integrator runs (whole fleet and per AUV) and what the paper's 600 s at 0.01 s costs, with
eq. (65) on, the Section 4 uncertainty (plant = 0.8 x nominal) and one controller period
(50 steps, tau held) per call, as the closed loop calls it. Times are wall clock after a
warm-up call (numba compilation and cache loading excluded).

Run: ``python benchmarks/plant_bench.py [--seconds S]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from auvdmpc.sim.plant import Plant
from auvdmpc.vehicle import torpedo

STEPS_PER_CALL = 50  # T_s = 0.5 s at dt = 0.01 s
PAPER_STEPS = 60_000  # 600 s at 0.01 s


def _fleet(n_auv: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    eta = np.column_stack(
        [
            rng.uniform(10, 40, n_auv),
            rng.uniform(0, 30, n_auv),
            rng.uniform(-10, 0, n_auv),
            rng.uniform(-np.pi / 18, np.pi / 18, n_auv),
            rng.uniform(0, np.pi, n_auv),
        ]
    )
    nu = rng.uniform(-0.2, 0.2, (n_auv, 5)) * np.array([5, 1, 1, 0.1, 0.5])
    tau = rng.uniform(-1, 1, (n_auv, 5)) * np.array([200, 300, 300, 5, 8])
    return eta, nu, tau


def measure(n_auv: int, seconds: float, with_current: bool) -> float:
    """Fleet plant steps per second for ``n_auv`` AUVs over about ``seconds`` of wall time."""
    nominal = torpedo()
    plant = Plant(nominal.scaled(0.8, 0.8, 0.8), nominal, disturbance_gain=1.0, dt=0.01)
    eta, nu, tau = _fleet(n_auv, np.random.default_rng(n_auv))
    bufs = [np.empty((STEPS_PER_CALL, n_auv, 5)) for _ in range(4)]
    current = np.tile([0.1, -0.05, 0.0], (STEPS_PER_CALL + 1, 1)) if with_current else None
    plant.advance(eta, nu, tau, 0.0, STEPS_PER_CALL, current, *bufs)  # warm-up
    calls = 0
    start = time.perf_counter()
    elapsed = 0.0
    while elapsed < seconds:
        plant.advance(eta, nu, tau, 0.5 * calls, STEPS_PER_CALL, current, *bufs)
        calls += 1
        elapsed = time.perf_counter() - start
    return calls * STEPS_PER_CALL / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="wall time per row [s]")
    args = parser.parse_args()
    header = (
        f"{'N':>5} {'current':>8} {'fleet steps/s':>14} {'AUV steps/s':>12} {'600 s run [s]':>14}"
    )
    print(header)
    print("-" * len(header))
    for n_auv in (4, 64, 256):
        for with_current in (False, True):
            rate = measure(n_auv, args.seconds, with_current)
            print(
                f"{n_auv:>5} {'yes' if with_current else 'no':>8} {rate:>14,.0f} "
                f"{rate * n_auv:>12,.0f} {PAPER_STEPS / rate:>14.3f}"
            )


if __name__ == "__main__":
    main()
