"""``auvdmpc export-bag RESULT_DIR OUT.mcap``: a run as a ROS 2 bag (MCAP storage).

Topics (the messages of docs/protocol.md, encoded by :mod:`auvdmpc.fleet.protocol`):

* ``/clock`` (rosgraph_msgs/Clock) at every logged sample;
* ``/auv<i>/odom`` (nav_msgs/Odometry): the true eta, nu of AUV i at every logged sample;
* ``/auv<i>/wrench`` (geometry_msgs/WrenchStamped): the applied tau at every logged sample;
* ``/auv<i>/target`` (nav_msgs/Path of one pose): its formation target eta_des = eta_r +
  r_if at every logged sample.

A result.nc holds no predicted plans (only the states, forces and targets), so the bag
has no ``/auv<i>/plan``; a fleet run publishes plans live on ``<fleet>/auv<i>/plan``.
Bag time is the simulated time (from 0). The bag is written into a temporary directory
next to OUT and its one MCAP file moved to OUT at the end, so OUT is complete or absent.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

from auvdmpc.fleet.protocol import (
    CLOCK,
    ODOMETRY,
    PATH,
    WRENCH,
    encode_clock,
    encode_plan,
    encode_state,
    encode_wrench,
    typestore,
)
from auvdmpc.results import load_result


class BagSummary(NamedTuple):
    path: Path
    messages: int
    topics: tuple[str, ...]


def bag_topics(n_auv: int) -> dict[str, str]:
    """Topic -> message type of a bag of ``n_auv`` vehicles."""
    topics = {"/clock": CLOCK}
    for i in range(n_auv):
        topics[f"/auv{i + 1}/odom"] = ODOMETRY
        topics[f"/auv{i + 1}/wrench"] = WRENCH
        topics[f"/auv{i + 1}/target"] = PATH
    return topics


def export_bag(result_dir: str | Path, out: str | Path) -> BagSummary:
    """Write the bag of the run in ``result_dir`` to ``out`` (an ``.mcap`` file).

    Raises
    ------
    ValueError
        When ``out`` does not end in ``.mcap``.
    OSError
        When ``result_dir`` has no readable result.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    out = Path(out)
    if out.suffix != ".mcap":
        raise ValueError(f"OUT: expected a file name ending in .mcap, got {str(out)!r}")
    ds, _ = load_result(result_dir)
    times = ds["time"].values
    eta, nu, tau = (ds[v].values for v in ("eta", "nu", "tau"))
    eta_des = ds["eta_des"].values
    n_auv = eta.shape[1]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    count = 0
    try:
        with Writer(tmp / "bag", version=8, storage_plugin=StoragePlugin.MCAP) as writer:
            store = typestore()
            conns = {
                topic: writer.add_connection(topic, msgtype, typestore=store)
                for topic, msgtype in bag_topics(n_auv).items()
            }
            for n, t in enumerate(times):
                stamp = round(float(t) * 1e9)
                writer.write(conns["/clock"], stamp, encode_clock(float(t)))
                count += 1
                for i in range(n_auv):
                    row = (eta[n, i], nu[n, i], tau[n, i], eta_des[n, i])
                    if not all(np.isfinite(x).all() for x in row):
                        continue  # a run stopped by a diverging state: no sample there
                    name = f"/auv{i + 1}"
                    writer.write(
                        conns[f"{name}/odom"], stamp, encode_state(i, t, eta[n, i], nu[n, i])
                    )
                    writer.write(conns[f"{name}/wrench"], stamp, encode_wrench(i, t, tau[n, i]))
                    writer.write(
                        conns[f"{name}/target"],
                        stamp,
                        encode_plan(i, float(t), 0.0, eta_des[n, i][None, :]),
                    )
                    count += 3
        (mcap,) = (tmp / "bag").glob("*.mcap")
        os.replace(mcap, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return BagSummary(out, count, tuple(bag_topics(n_auv)))
