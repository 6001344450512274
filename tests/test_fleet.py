"""The fleet as processes (docs/protocol.md): lockstep equals the in-process run, a killed
agent is a stopped vehicle and a restarted one rejoins, the agents end with their world,
and no process is left behind. Every test has a time limit (pytest-timeout)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest

pytest.importorskip("zenoh")
pytest.importorskip("rosbags")

from auvdmpc import builtin_scenario
from auvdmpc.experiments.runner import apply_run_options, simulate
from auvdmpc.fleet.protocol import DropCounter, decode_clock, world_key
from auvdmpc.fleet.run import run_fleet
from auvdmpc.fleet.session import free_tcp_endpoint, open_session
from auvdmpc.fleet.world import FleetOptions

pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]

#: Wall-time logs: the only arrays that may differ between equal runs.
WALL_TIMES = {"qp_time", "controller_time"}


def _scenario(duration: float):
    return apply_run_options(builtin_scenario("paper"), duration=duration)


def _no_children_left() -> None:
    """No agent process of this test process survives it."""
    deadline = time.monotonic() + 15
    while psutil.Process().children(recursive=True):
        if time.monotonic() > deadline:
            left = psutil.Process().children(recursive=True)
            for proc in left:
                proc.kill()
            pytest.fail(f"processes left behind: {[p.pid for p in left]}")
        time.sleep(0.1)


def _acoustic_robust(duration: float):
    """The acoustic link (plans as codec frames), robust collision rows, logged plans."""
    from pathlib import Path

    from auvdmpc.config import load_scenario, with_overrides

    path = Path(__file__).resolve().parents[1] / "examples" / "comm" / "acoustic_500bps.yaml"
    overrides = {"outer.collision.form": "robust", "output.plans": True}
    return apply_run_options(with_overrides(load_scenario(path), overrides), duration=duration)


@pytest.mark.parametrize("make", [_scenario, _acoustic_robust], ids=["paper", "acoustic-robust"])
def test_lockstep_fleet_equals_the_in_process_run(tmp_path, make):
    scenario = make(3.0 if make is _scenario else 8.0)
    ref = simulate(scenario).dataset
    run = run_fleet(
        scenario, options=FleetOptions(startup_timeout=600), log_dir=tmp_path / "agents"
    )
    _no_children_left()
    got = run.dataset
    assert run.complete
    assert set(got.data_vars) == set(ref.data_vars)
    for name in ref.data_vars:
        if name in WALL_TIMES:
            continue
        a, b = ref[name].values, got[name].values
        assert a.shape == b.shape, name
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12, err_msg=name)
    agents = run.metrics["fleet"]["agents"]
    assert [a["periods_answered"] for a in agents] == [scenario.n_periods] * scenario.n_auv
    assert all(a["deadline_misses"] == 0 and a["estimates_held"] == 0 for a in agents)
    assert run.metrics["fleet"]["payloads_dropped"] == {}
    if make is _acoustic_robust:  # frames did cross, and the safety layer's logs came back
        assert ref["bytes_sent"].values.sum() > 0 and ref["messages_received"].values.sum() > 0
        assert np.isfinite(got["tube_error"].values).any()


def test_a_killed_agent_is_a_stopped_vehicle_and_a_restarted_one_rejoins(tmp_path):
    scenario = _scenario(4.0)
    opts = FleetOptions(kill=((1, 1.0),), restart=((1, 2.0),), startup_timeout=600)
    run = run_fleet(scenario, options=opts, log_dir=tmp_path / "agents")
    _no_children_left()
    assert run.complete
    ds = run.dataset
    t = ds["time"].values
    tau2 = ds["tau"].values[:, 1]
    gone = (t >= 1.0) & (t < 2.0)
    assert np.all(tau2[gone] == 0.0)  # a stopped vehicle: no force while its agent is gone
    assert np.all(np.abs(tau2[t >= 2.0]).sum(axis=1) > 0)  # the new agent steers again
    others = np.delete(ds["tau"].values, 1, axis=1)
    assert np.all(np.abs(others[gone]).sum(axis=2) > 0)
    auv2 = run.metrics["fleet"]["agents"][1]
    assert [e["event"] for e in auv2["events"]] == ["lost", "joined"]
    assert [e["t"] for e in auv2["events"]] == [1.0, 2.0]
    assert auv2["stopped_periods"] == 2
    assert auv2["periods_answered"] == scenario.n_periods - 2
    # no pair closer than r_s, read from the logged positions
    pos = ds["eta"].values[:, :, :3]
    gaps = np.linalg.norm(pos[:, :, None] - pos[:, None, :], axis=3)
    gaps[:, np.arange(4), np.arange(4)] = np.inf
    assert gaps.min() >= scenario.outer.collision.r_s


def test_the_agents_end_when_their_world_is_killed(tmp_path):
    endpoint = free_tcp_endpoint()
    world = subprocess.Popen(
        [
            sys.executable, "-m", "auvdmpc.cli", "fleet", "paper", "--realtime",
            "--duration", "600", "--listen", endpoint, "--out", str(tmp_path / "run"), "--quiet",
        ],
        stdin=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        clock: list[float | None] = []
        drops = DropCounter()
        with (
            open_session(connect=[endpoint]) as session,
            session.declare_subscriber(
                world_key("auvdmpc", "clock"),
                lambda s: clock.append(decode_clock(s.payload.to_bytes(), drops)),
            ),
        ):
            deadline = time.monotonic() + 600
            while len(clock) < 3 and time.monotonic() < deadline and world.poll() is None:
                time.sleep(0.2)
        assert len(clock) >= 3, "the fleet never started"
        assert clock[:3] == [0.0, 0.5, 1.0] and drops.total == 0
        agents = psutil.Process(world.pid).children()
        assert len(agents) == 4
        world.send_signal(signal.SIGKILL)
        world.wait()
        _, alive = psutil.wait_procs(agents, timeout=30)
        assert not alive, f"agents still running after their world died: {alive}"
    finally:
        if world.poll() is None:
            world.kill()
            world.wait()
        for proc in psutil.Process().children(recursive=True):
            proc.kill()
    assert not (tmp_path / "run" / "result.nc").exists()  # a crashed run writes no result


def test_an_agent_without_a_world_gives_up_with_one_error_line():
    proc = subprocess.run(
        [
            sys.executable, "-m", "auvdmpc.cli", "agent", "paper", "--auv", "1",
            "--connect", free_tcp_endpoint(), "--startup-timeout", "1",
        ],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 3
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("error: no world at tcp/")
