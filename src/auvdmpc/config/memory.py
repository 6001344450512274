"""The memory model of a run: what its result Dataset and per-pair arrays take.

A scenario whose run would not fit (:data:`MEMORY_LIMIT_BYTES`) is rejected when it is
validated, before anything is allocated; :func:`run_memory_bytes` is also what decides
whether a run streams its logs to disk (``output.stream_above_mb``).
"""

from __future__ import annotations

import math

from auvdmpc.config.fields import DIVISION_TOLERANCE

#: Largest estimated memory of one run (result Dataset plus per-pair arrays), bytes.
MEMORY_LIMIT_BYTES = 8 * 10**9

LOG_VARIABLES_PER_AUV = 7
"""5-vector variables logged per AUV and time sample: eta, nu, tau, tau_d, tau_d_hat,
eta_des, v_cmd (docs/results.md)."""
PERIOD_VARIABLES_PER_AUV = 11
"""Scalars logged per AUV and period: qp_time, qp_iterations, qp_status, active_set (two
loops each), slack, controller_time, n_ca_constraints (docs/results.md)."""
PAIR_FLOATS = 6
"""8-byte values held per ordered AUV pair: the adjacency (the scenario's and the
CommunicationGraph's) and the pairwise slot differences (3) and distances of
auvdmpc.formation.formation_offsets."""


def gigabytes(n_bytes: float) -> str:
    return f"{n_bytes / 1e9:.3g} GB"


def pair_bytes(n_auv: int) -> int:
    """Memory of the values kept per ordered AUV pair (see ``PAIR_FLOATS``)."""
    return 8 * PAIR_FLOATS * n_auv**2


def run_memory_bytes(
    n_auv: int,
    duration: float,
    controller_period: float,
    plant_step: float,
    log_every: int,
    n_observers: int,
    plan_values: int = 0,
) -> float:
    """Estimated memory of one run [bytes]: the result Dataset plus the N x N graph arrays
    (inf when its samples are too many to count).

    Counts the float64 variables of docs/results.md: seven 5-vectors per AUV and logged
    sample plus one per observer (``tau_d_hat_all``), the 5-vector ``eta_ref``, eleven
    scalars per AUV and period, and six values per AUV pair (adjacency copies, pairwise slot
    geometry).

    Parameters
    ----------
    n_auv, duration, controller_period, plant_step, log_every
        As in the scenario (N, s, s, s, plant steps).
    n_observers
        Observers whose estimate is logged (the active one plus the compared ones).
    plan_values
        Values of the logged plan per AUV and period (``output.plans``: 5 Np; 0: off).
    """
    samples = duration / (plant_step * log_every)
    periods = duration / controller_period
    if not (math.isfinite(samples) and math.isfinite(periods)):
        return math.inf  # too many samples to count (duration 1e308 s): above any limit
    n_samples = math.floor(samples + DIVISION_TOLERANCE) + 1
    n_periods = math.floor(periods + DIVISION_TOLERANCE)
    per_sample = 5 * n_auv * (LOG_VARIABLES_PER_AUV + n_observers) + 5
    per_period = (PERIOD_VARIABLES_PER_AUV + plan_values) * n_auv
    floats = n_samples * per_sample + n_periods * per_period
    return 8 * floats + pair_bytes(n_auv)
