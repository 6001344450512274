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


def test_logged_plans_become_paths_with_every_pose_of_result_nc(tmp_path):
    """output.plans: result.nc logs each vehicle's plan per period; the bag's /auv<i>/plan
    (nav_msgs/Path) holds them, read back with rosbags and checked field by field."""
    import xarray as xr

    from auvdmpc.config import with_overrides

    scenario = apply_run_options(
        with_overrides(builtin_scenario("paper"), {"output.plans": True}), duration=2.0
    )
    run = simulate(scenario)
    out = write_run(run, tmp_path / "run")
    bag = tmp_path / "run.mcap"
    assert main(["export-bag", str(out), str(bag), "--quiet"]) == 0
    ds = xr.open_dataset(out / "result.nc", engine="h5netcdf").load()
    plan, period = ds["plan"].values, ds["period"].values
    assert plan.shape == (len(period), 4, scenario.outer.Np, 5) and np.isfinite(plan).all()
    Ts = scenario.controller_period
    store = typestore()
    paths: dict[str, list] = {}
    with Reader(bag) as reader:
        assert reader.message_count == len(ds["time"]) * 13 + plan.shape[0] * 4
        for conn, stamp, raw in reader.messages():
            if conn.topic.endswith("/plan"):
                assert conn.msgtype == "nav_msgs/msg/Path"
                paths.setdefault(conn.topic, []).append(
                    (stamp, store.deserialize_cdr(raw, conn.msgtype))
                )
    for i in range(4):
        got = paths[f"/auv{i + 1}/plan"]
        assert [s for s, _ in got] == [round(t * 1e9) for t in period]
        for k, (_, msg) in enumerate(got):
            assert msg.header.frame_id == "auvdmpc/1"
            assert len(msg.poses) == scenario.outer.Np
            for m, pose in enumerate(msg.poses):
                y = plan[k, i, m]
                p, q = pose.pose.position, pose.pose.orientation
                assert (p.x, p.y, p.z) == tuple(y[:3])
                np.testing.assert_allclose(pitch_yaw(q.x, q.y, q.z, q.w), y[3:], atol=1e-12)
                t = pose.header.stamp.sec + 1e-9 * pose.header.stamp.nanosec
                assert t == pytest.approx((k + m + 1) * Ts, abs=1e-9)
                assert pose.header.frame_id == f"auvdmpc/1/auv{i + 1}"
    # the logged plan is the one the agent computed: y(k+1|k) predicts the pose at k+1
    eta = ds["eta"].values
    per_sample = round(Ts / float(ds["time"].values[1] - ds["time"].values[0]))
    next_pose = eta[3 * per_sample :: per_sample][: len(period) - 3, :, :2]
    assert np.abs(plan[2:-1, :, 0, :2] - next_pose).max() < 0.5


def test_a_run_without_logged_plans_says_where_the_plan_topics_went(run_dir, tmp_path, capsys):
    assert main(["export-bag", str(run_dir), str(tmp_path / "x.mcap")]) == 0
    out = capsys.readouterr().out
    assert "13 topics" in out and "output.plans: true" in out
