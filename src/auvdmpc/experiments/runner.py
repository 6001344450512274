"""One closed-loop run: scenario in, Dataset and metrics out (and, optionally, files).

This is the whole public workflow in three calls::

    scenario = auvdmpc.builtin_scenario("paper")
    run = auvdmpc.simulate(scenario, scheme="a")
    auvdmpc.write_run(run, "out/a")
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from auvdmpc import __version__
from auvdmpc.config import Scenario, scenario_to_yaml, with_overrides
from auvdmpc.metrics.run import compute_metrics
from auvdmpc.results import ResultStream, make_dataset, write_dataset, write_json
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import ClosedLoopLogs, ClosedLoopSetup, run_closed_loop, trim
from auvdmpc.sim.stop import StopReason


@dataclass(frozen=True)
class RunResult:
    """A finished (or stopped) run."""

    dataset: xr.Dataset
    """The result Dataset (docs/results.md)."""
    metrics: dict[str, Any]
    """Every metric of docs/metrics.md."""
    stop_reason: StopReason = StopReason.COMPLETED
    """Why the run ended (``metrics["reason"]`` says it in words)."""

    @property
    def complete(self) -> bool:
        """Whether the run reached its duration."""
        return bool(self.metrics["complete"])


def apply_run_options(
    scenario: Scenario,
    *,
    scheme: str | None = None,
    seed: int | None = None,
    duration: float | None = None,
) -> Scenario:
    """``scenario`` with a new scheme, seed or duration, validated again (a new duration
    must still be a multiple of the period, etc.).

    Raises
    ------
    ScenarioError
        When the scenario is invalid with them; the message names the field.
    """
    updates: dict[str, Any] = {}
    if seed is not None:
        updates["seed"] = int(seed)
    if duration is not None:
        updates["duration"] = float(duration)
    if scheme is not None:
        updates["scheme"] = scheme
    if not updates:
        return scenario
    return with_overrides(scenario, updates)


def simulate(
    scenario: Scenario,
    *,
    scheme: str | None = None,
    seed: int | None = None,
    duration: float | None = None,
    collision: bool | None = None,
    progress: Callable[[int, int], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> RunResult:
    """Run ``scenario`` in closed loop and return its Dataset and metrics.

    Parameters
    ----------
    scenario
        A validated scenario (:func:`auvdmpc.load_scenario`, :func:`auvdmpc.builtin_scenario`).
    scheme, seed, duration, collision
        Overrides of ``scheme``, ``seed``, ``duration`` and ``outer.collision.enabled``.
    progress
        Called as ``progress(done, total)`` after every controller period.
    should_stop
        Polled before every period; returning True stops the run (marked incomplete).

    Notes
    -----
    A run whose state diverges (NaN, pitch beyond 80 degrees) or that is interrupted is
    not an exception: its result holds everything up to that point, with
    ``metrics["complete"] = False`` and the reason.

    A run whose estimated logs exceed ``output.stream_above_mb`` streams them to a
    temporary file in blocks (:class:`auvdmpc.results.ResultStream`); its Dataset reads
    that file lazily until :func:`write_run` copies it.
    """
    scenario = apply_run_options(scenario, scheme=scheme, seed=seed, duration=duration)
    setup = build_setup(scenario, collision=collision, progress=progress, should_stop=should_stop)
    setup.sink = _stream_if_large(scenario, setup)
    logs = run_closed_loop(setup)
    return run_result(scenario, setup, logs, collision)


def run_result(
    scenario: Scenario, setup: ClosedLoopSetup, logs: ClosedLoopLogs, collision: bool | None
) -> RunResult:
    """The Dataset (attributes included) and metrics of a finished closed loop."""
    attrs = _attributes(scenario, logs, collision)
    if isinstance(setup.sink, ResultStream):
        ds = setup.sink.finish(attrs)
    else:
        time_s, period_s, arrays = trim(logs)
        ds = make_dataset(
            time=time_s,
            period=period_s,
            n_auv=len(setup.agents),
            observers=setup.observer_names,
            arrays=arrays,
            attrs=attrs,
        )
    return RunResult(dataset=ds, metrics=compute_metrics(ds), stop_reason=logs.stop)


def _stream_if_large(scenario: Scenario, setup: ClosedLoopSetup) -> ResultStream | None:
    """A stream for the logs when they would exceed ``output.stream_above_mb``, else None."""
    limit = scenario.output.stream_above_mb * 1e6
    if scenario.memory_bytes() <= limit:
        return None
    per_period = scenario.memory_bytes() / max(scenario.n_periods, 1)
    return ResultStream(
        len(setup.agents), setup.observer_names, max(1, int(limit / 8 / per_period))
    )


def _attributes(scenario: Scenario, logs: ClosedLoopLogs, collision: bool | None) -> dict[str, Any]:
    """The result's attributes (docs/results.md): the run's setup, outcome and timings."""
    col = scenario.outer.collision
    ca_on = col.enabled if collision is None else collision
    return {
        "title": f"auvdmpc run of scenario {scenario.name!r}",
        "scenario": scenario_to_yaml(scenario),
        "scenario_name": scenario.name,
        "scheme": scenario.scheme,
        "seed": int(scenario.seed),
        "auvdmpc_version": __version__,
        "complete": bool(logs.complete),
        "reason": logs.reason,
        "controller_period": scenario.controller_period,
        "plant_step": scenario.plant_step,
        "requested_duration": scenario.duration,
        "simulated_time": logs.periods_done * scenario.controller_period,
        "r_s": col.r_s,
        "r_d": col.r_d,
        "collision_avoidance": bool(ca_on),
        **({} if scenario.comm.is_default else {"channel_bit_rate": scenario.comm.bit_rate}),
        "collision_form": col.form,
        "safety_anchor": col.anchor if col.form == "robust" else np.nan,
        "tau_min": np.asarray(scenario.inner.tau_min),
        "tau_max": np.asarray(scenario.inner.tau_max),
        "u_v_min": np.asarray(scenario.outer.u_min),
        "u_v_max": np.asarray(scenario.outer.u_max),
        "wall_time": logs.wall_time,
        "plant_time": logs.plant_time,
        "observer_time": logs.observer_time,
        "logging_time": logs.logging_time,
        "stale_neighbour_events": logs.stale_events,
        **logs.counters,
    }


def write_run(run: RunResult, directory: str | Path) -> Path:
    """Write ``result.nc`` and ``metrics.json`` into ``directory``, each atomically.

    The Dataset is written first, so a ``metrics.json`` on disk always describes a
    complete ``result.nc`` next to it.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    write_dataset(out / "result.nc", run.dataset)
    write_json(out / "metrics.json", run.metrics)
    return out
