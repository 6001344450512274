"""``auvdmpc fleet``: the world and one agent process per vehicle on loopback.

The run writes what ``auvdmpc run`` writes (result.nc, metrics.json, through
:func:`auvdmpc.experiments.runner.run_result`), with ``metrics["fleet"]`` added: the mode,
speed, endpoint and per agent the deadline misses, message latencies and CPU time
(docs/protocol.md). The agents read the exact scenario the world runs (written to a
temporary YAML file), so their controllers are the world's.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path
from typing import Any

from auvdmpc.config import Scenario, scenario_to_yaml
from auvdmpc.experiments.runner import RunResult, run_result
from auvdmpc.fleet.links import FleetLinks
from auvdmpc.fleet.session import free_tcp_endpoint
from auvdmpc.fleet.world import FleetOptions, World, validate_options
from auvdmpc.sim.build import build_setup


class FleetStartError(RuntimeError):
    """The agent processes did not come up."""


def agent_command(
    scenario_file: Path, i: int, endpoint: str, fleet: str, collision: bool | None
) -> list[str]:
    """The command line of vehicle ``i``'s agent (this Python, ``auvdmpc agent``)."""
    argv = [
        sys.executable, "-m", "auvdmpc.cli", "agent", str(scenario_file),
        "--auv", str(i + 1), "--connect", endpoint, "--fleet", fleet, "--quiet",
    ]  # fmt: skip
    if collision is not None:
        argv += ["--collision", "on" if collision else "off"]
    return argv


def run_fleet(
    scenario: Scenario,
    *,
    collision: bool | None = None,
    options: FleetOptions | None = None,
    fleet: str = "auvdmpc",
    endpoint: str | None = None,
    log_dir: Path | None = None,
) -> RunResult:
    """Run ``scenario`` (overrides already applied) as a fleet of processes.

    Raises
    ------
    ValueError
        For invalid options.
    FleetStartError
        When the agents do not come up within ``options.startup_timeout``.
    """
    opts = validate_options(options or FleetOptions(), scenario.n_auv)
    endpoint = endpoint or free_tcp_endpoint()
    setup = build_setup(scenario, collision=collision)
    with tempfile.TemporaryDirectory(prefix="auvdmpc-fleet-") as tmp:
        scenario_file = Path(tmp) / "scenario.yaml"
        scenario_file.write_text(scenario_to_yaml(scenario), encoding="utf-8")
        with FleetLinks(
            scenario.n_auv,
            fleet,
            endpoint,
            lambda i: agent_command(scenario_file, i, endpoint, fleet, collision),
            log_dir,
        ) as links:
            everyone = list(range(scenario.n_auv))
            for i in everyone:
                links.spawn(i)
            if not links.wait_alive(everyone, opts.startup_timeout):
                missing = [i + 1 for i in everyone if not links.alive[i]]
                raise FleetStartError(
                    f"agents of AUVs {missing} did not come up within "
                    f"{opts.startup_timeout:g} s (see their logs)"
                )
            logs = World(setup, links, opts).run()
            agents = [rec.summary() for rec in links.records]
            drops = dict(links.drops.counts)
    run = run_result(scenario, setup, logs, collision)
    fleet_metrics: dict[str, Any] = {
        "mode": opts.mode.value,
        "speed": opts.speed,
        "deadline_fraction": opts.deadline_fraction,
        "on_miss": opts.on_miss.value,
        "endpoint": endpoint,
        "payloads_dropped": drops,
        "agents": agents,
    }
    run.metrics["fleet"] = fleet_metrics
    return run
