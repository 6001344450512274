"""``auvdmpc export-bag``: a result.nc as a ROS 2 bag (MCAP), read back with rosbags."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rosbags")

from rosbags.rosbag2 import Reader

from auvdmpc import builtin_scenario
from auvdmpc.cli import main
from auvdmpc.experiments.runner import apply_run_options, simulate, write_run
from auvdmpc.fleet.protocol import pitch_yaw, typestore


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    write_run(simulate(apply_run_options(builtin_scenario("paper"), duration=2.0)), out)
    return out


def test_the_bag_holds_every_logged_sample_of_every_vehicle(run_dir, tmp_path):
    import xarray as xr

    bag = tmp_path / "out" / "run.mcap"
    assert main(["export-bag", str(run_dir), str(bag), "--quiet"]) == 0
    assert sorted(p.name for p in bag.parent.iterdir()) == ["run.mcap"]  # no temporary left
    ds = xr.open_dataset(run_dir / "result.nc", engine="h5netcdf").load()
    t = ds["time"].values
    store = typestore()
    seen: dict[str, list] = {}
    with Reader(bag) as reader:
        assert reader.message_count == len(t) * (1 + 3 * 4)
        for conn, stamp, raw in reader.messages():
            seen.setdefault(conn.topic, []).append(
                (stamp, store.deserialize_cdr(raw, conn.msgtype))
            )
        types = {c.topic: c.msgtype for c in reader.connections}
    assert types["/auv3/odom"] == "nav_msgs/msg/Odometry"
    assert types["/auv3/wrench"] == "geometry_msgs/msg/WrenchStamped"
    assert types["/clock"] == "rosgraph_msgs/msg/Clock"
    for i in range(4):
        odom = seen[f"/auv{i + 1}/odom"]
        wrench = seen[f"/auv{i + 1}/wrench"]
        assert [s for s, _ in odom] == [round(x * 1e9) for x in t]
        for n, ((_, o), (_, w)) in enumerate(zip(odom, wrench, strict=True)):
            eta = ds["eta"].values[n, i]
            p, q = o.pose.pose.position, o.pose.pose.orientation
            assert (p.x, p.y, p.z) == tuple(eta[:3])
            np.testing.assert_allclose(pitch_yaw(q.x, q.y, q.z, q.w), eta[3:], atol=1e-12)
            assert o.twist.twist.linear.x == ds["nu"].values[n, i, 0]
            assert o.twist.twist.angular.z == ds["nu"].values[n, i, 4]
            assert w.wrench.force.x == ds["tau"].values[n, i, 0]
            assert w.wrench.torque.y == ds["tau"].values[n, i, 3]


def test_bad_arguments_are_one_line_errors(run_dir, tmp_path, capsys):
    assert main(["export-bag", str(tmp_path), str(tmp_path / "x.mcap")]) == 2
    assert main(["export-bag", str(run_dir), str(tmp_path / "x.bag")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all(line.startswith("error: ") for line in err)
    assert "result.nc" in err[0] and ".mcap" in err[1]
