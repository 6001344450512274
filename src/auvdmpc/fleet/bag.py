"""``auvdmpc export-bag RESULT_DIR OUT.mcap``: a run as a ROS 2 bag (MCAP storage).

Topics (the messages of docs/protocol.md, encoded by :mod:`auvdmpc.fleet.protocol`):

* ``/clock`` (rosgraph_msgs/Clock) at every logged sample;
* ``/auv<i>/odom`` (nav_msgs/Odometry): the true eta, nu of AUV i at every logged sample;
* ``/auv<i>/wrench`` (geometry_msgs/WrenchStamped): the applied tau at every logged sample;
* ``/auv<i>/target`` (nav_msgs/Path of one pose): its formation target eta_des = eta_r +
  r_if at every logged sample;
* ``/auv<i>/plan`` (nav_msgs/Path of Np poses): the plan y(k+1..k+Np|k) AUV i computed at
  every period k, stamped k T_s (its poses (k + m) T_s), when the run logged its plans
  (``output.plans``: the variable ``plan``); a period without a plan (a fleet agent that
  missed its deadline) has no message.

Bag time is the simulated time (from 0). The bag is written into a temporary directory
next to OUT and its one MCAP file moved to OUT at the end, so OUT is complete or absent.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, NamedTuple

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


def bag_topics(n_auv: int, plans: bool = False) -> dict[str, str]:
    """Topic -> message type of a bag of ``n_auv`` vehicles (``plans``: with their plans)."""
    topics = {"/clock": CLOCK}
    for i in range(n_auv):
        topics[f"/auv{i + 1}/odom"] = ODOMETRY
        topics[f"/auv{i + 1}/wrench"] = WRENCH
        topics[f"/auv{i + 1}/target"] = PATH
        if plans:
            topics[f"/auv{i + 1}/plan"] = PATH
    return topics


class _Plans:
    """The logged plans of a run (period times, (period, auv, Np, 5) plans, T_s), written
    into the bag in time order."""

    def __init__(self, times: Any, plans: Any, period: float) -> None:
        self.times, self.plans, self.period = times, plans, period
        self.next = 0
        """The first period not written yet."""

    def write_until(self, writer: Any, conns: dict[str, Any], t: float) -> int:
        """Write the plans of the periods up to time ``t``; returns the messages written."""
        count = 0
        while self.next < len(self.times) and self.times[self.next] <= t:
            tk = float(self.times[self.next])
            for i, y in enumerate(self.plans[self.next]):
                if np.isfinite(y).all():
                    payload = encode_plan(i, tk, self.period, y)
                    writer.write(conns[f"/auv{i + 1}/plan"], round(tk * 1e9), payload)
                    count += 1
            self.next += 1
        return count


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
    plans = None
    if "plan" in ds:
        period_s = float(ds.attrs["controller_period"])
        plans = _Plans(ds["period"].values, ds["plan"].values, period_s)
    topics = bag_topics(n_auv, plans is not None)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    count = 0
    try:
        with Writer(tmp / "bag", version=8, storage_plugin=StoragePlugin.MCAP) as writer:
            store = typestore()
            conns = {
                topic: writer.add_connection(topic, msgtype, typestore=store)
                for topic, msgtype in topics.items()
            }
            for n, t in enumerate(times):
                stamp = round(float(t) * 1e9)
                writer.write(conns["/clock"], stamp, encode_clock(float(t)))
                count += 1
                if plans is not None:
                    count += plans.write_until(writer, conns, float(t))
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
            if plans is not None:  # periods after the last logged sample
                count += plans.write_until(writer, conns, math.inf)
        (mcap,) = (tmp / "bag").glob("*.mcap")
        os.replace(mcap, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return BagSummary(out, count, tuple(topics))
