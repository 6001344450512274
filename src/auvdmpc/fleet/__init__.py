"""The fleet as processes: one world and one agent process per vehicle over Zenoh.

* :mod:`auvdmpc.fleet.protocol`: key expressions and payloads (docs/protocol.md);
* :mod:`auvdmpc.fleet.session`: Zenoh sessions (peer mode, explicit endpoints);
* :mod:`auvdmpc.fleet.node`: one vehicle's :class:`auvdmpc.agent.Agent` as a process;
* :mod:`auvdmpc.fleet.world`: the world's closed loop (a ``ClosedLoopRun``);
* :mod:`auvdmpc.fleet.links`: the world's session, agent processes and counters;
* :mod:`auvdmpc.fleet.run`: ``auvdmpc fleet``;
* :mod:`auvdmpc.fleet.bag`: a result.nc as a ROS 2 bag (MCAP).

Needs the ``fleet`` extra (``pip install auvdmpc[fleet]``): eclipse-zenoh and rosbags.
"""
