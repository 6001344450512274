"""Time PlanExchange.proximity_candidates for N random 20-sample plans (best of 5 x 2000).

Run: ``python benchmarks/proximity_bench.py``; prefix ``PYTHONPATH=<other src>`` to time
another revision side by side.
"""

import time

import numpy as np

from auvdmpc.network import Message, PlanExchange

CALLS = 2000
REPEATS = 5


def best_call_time_us(n: int) -> float:
    """Best mean time per call over REPEATS batches of CALLS calls [us]."""
    exchange = PlanExchange(n, np.zeros((n, n)))
    rng = np.random.default_rng(0)
    exchange.post([Message(i, 0, rng.uniform(0.0, 30.0, (20, 5))) for i in range(n)])
    for _ in range(200):  # warm-up
        exchange.proximity_candidates(6.0)
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(CALLS):
            exchange.proximity_candidates(6.0)
        best = min(best, (time.perf_counter() - start) / CALLS * 1e6)
    return best


if __name__ == "__main__":
    print(", ".join(f"N={n}: {best_call_time_us(n):.1f} us" for n in (4, 16)))
