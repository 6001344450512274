"""The world's side of the Zenoh links: agent processes, liveliness, frames in and out.

:class:`FleetLinks` owns the world's session (it listens; the agents connect), one
liveliness token (``<fleet>/world/alive``: while it exists the agents run), the agent
processes it started, and the per-agent counters of a fleet run (deadline misses,
latencies, CPU time, losses and rejoins). Every process it started is ended when it
closes: first by closing the session (the agents see the world's token go and exit),
then, after a grace period, by SIGKILL of that process id.
"""

from __future__ import annotations

import contextlib
import queue
import signal
import subprocess
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from auvdmpc.fleet.protocol import (
    STATS_FIELDS,
    DropCounter,
    DropReason,
    Frame,
    FrameKind,
    RecordType,
    decode_frame,
    encode_clock,
    encode_state,
    vehicle_key,
    world_key,
)
from auvdmpc.fleet.session import open_session

#: Seconds an agent gets to exit after the world's token is gone, before SIGKILL.
EXIT_GRACE_S = 10.0
_LATENCY = STATS_FIELDS.index("input_latency")
_CPU = STATS_FIELDS.index("cpu_time")


@dataclass
class AgentRecord:
    """What the world saw of one agent in a run (metrics.json ``fleet.agents``)."""

    answered: int = 0
    """Periods whose output arrived in time."""
    deadline_misses: int = 0
    """Periods without output in time while the agent was alive (previous force held)."""
    late: int = 0
    """Outputs that arrived after their period's deadline (dropped)."""
    scheduled_periods: int = 0
    """Missed periods flown on the force schedule of the last answer used."""
    schedule_exhausted: int = 0
    """Of those, periods past the schedule's end (its last force held)."""
    stopped_periods: int = 0
    """Periods the vehicle spent stopped because its agent was gone."""
    latency_in: list[float] = field(default_factory=list)
    """World -> agent delivery times of the input frames [s]."""
    latency_out: list[float] = field(default_factory=list)
    """Agent -> world delivery times of the output frames [s]."""
    estimates_held: int = 0
    """Logged samples whose observer estimates never arrived (the last one is logged)."""
    cpu_first: float | None = None
    """CPU time the current agent process reported with its first answer [s]."""
    cpu_last: float = 0.0
    cpu_before: float = 0.0
    """CPU time of the earlier processes of this vehicle during the run [s]."""
    events: list[tuple[str, float]] = field(default_factory=list)
    """("lost" | "joined", simulated time) of every change of liveliness after the start."""

    @property
    def cpu_time(self) -> float:
        """CPU time of the agent process(es) between their first and last answer [s]."""
        first = self.cpu_last if self.cpu_first is None else self.cpu_first
        return self.cpu_before + self.cpu_last - first

    def summary(self) -> dict[str, Any]:
        def pct(values: list[float], q: float) -> float | None:
            return float(np.percentile(values, q)) if values else None

        periods = self.answered + self.deadline_misses
        return {
            "periods_answered": self.answered,
            "deadline_misses": self.deadline_misses,
            "deadline_misses_per_1000": 1000.0 * self.deadline_misses / periods
            if periods
            else None,
            "late_outputs": self.late,
            "scheduled_periods": self.scheduled_periods,
            "schedule_exhausted": self.schedule_exhausted,
            "stopped_periods": self.stopped_periods,
            "estimates_held": self.estimates_held,
            "latency_in_p50_s": pct(self.latency_in, 50),
            "latency_in_p99_s": pct(self.latency_in, 99),
            "latency_out_p50_s": pct(self.latency_out, 50),
            "latency_out_p99_s": pct(self.latency_out, 99),
            "cpu_time_s": self.cpu_time,
            "events": [{"event": e, "t": t} for e, t in self.events],
        }


class FleetLinks:
    """The world's session, its agents' processes and what arrives from them.

    Parameters
    ----------
    n_auv
        Number of vehicles (agents auv1..auvN).
    fleet
        Key prefix.
    endpoint
        The world's listening endpoint ``tcp/HOST:PORT``.
    agent_argv
        ``agent_argv(index)`` -> the command line of vehicle ``index``'s agent process.
    log_dir
        Where each agent's stderr goes (``auv<i>.log``); None discards it.
    """

    def __init__(
        self,
        n_auv: int,
        fleet: str,
        endpoint: str,
        agent_argv: Callable[[int], Sequence[str]],
        log_dir: Path | None = None,
    ) -> None:
        self.n = n_auv
        self.fleet = fleet
        self.endpoint = endpoint
        self._argv = agent_argv
        self._log_dir = log_dir
        self.records = [AgentRecord() for _ in range(n_auv)]
        self.drops = DropCounter()
        self.alive = [False] * n_auv
        self._procs: list[subprocess.Popen[bytes] | None] = [None] * n_auv
        self._outputs: queue.SimpleQueue[tuple[int, bytes, int]] = queue.SimpleQueue()
        self._stack = contextlib.ExitStack()
        self._session: Any = None
        self._inputs: list[Any] = []
        self._states: list[Any] = []
        self._clock: Any = None

    # -- lifetime --------------------------------------------------------------------------
    def __enter__(self) -> FleetLinks:
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _open(self) -> None:
        # rosbags builds a message type's serializer on first use: not in the first deadline
        encode_clock(0.0)
        encode_state(0, 0.0, np.zeros(5), np.zeros(5))
        st = self._stack
        self._session = st.enter_context(open_session(listen=[self.endpoint]))
        s = self._session
        prefix = self.fleet
        st.enter_context(s.declare_subscriber(f"{prefix}/*/output", self._on_output))
        st.enter_context(
            s.liveliness().declare_subscriber(f"{prefix}/*/alive", self._on_alive, history=True)
        )
        self._inputs = [  # express: sent at once, not batched (the loop waits for them)
            st.enter_context(s.declare_publisher(vehicle_key(prefix, i, "input"), express=True))
            for i in range(self.n)
        ]
        self._states = [
            st.enter_context(s.declare_publisher(vehicle_key(prefix, i, "state")))
            for i in range(self.n)
        ]
        self._clock = st.enter_context(s.declare_publisher(world_key(prefix, "clock")))
        st.enter_context(s.liveliness().declare_token(world_key(prefix, "alive")))

    def close(self) -> None:
        """Close the session (the agents exit), then end any agent process still running."""
        self._stack.close()
        deadline = time.monotonic() + EXIT_GRACE_S
        for i, proc in enumerate(self._procs):
            if proc is None:
                continue
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGKILL)
                proc.wait()
            self._procs[i] = None

    # -- callbacks (zenoh's threads: only queue and flag) ----------------------------------
    def _vehicle_of(self, key: str) -> int | None:
        parts = key.split("/")
        name = parts[1] if len(parts) == 3 else ""
        if name.startswith("auv") and name[3:].isdigit() and 1 <= int(name[3:]) <= self.n:
            return int(name[3:]) - 1
        return None

    def _on_output(self, sample: Any) -> None:
        i = self._vehicle_of(str(sample.key_expr))
        if i is None:
            self.drops.drop("output", DropReason.SENDER)
            return
        self._outputs.put((i, sample.payload.to_bytes(), time.monotonic_ns()))

    def _on_alive(self, sample: Any) -> None:
        import zenoh

        i = self._vehicle_of(str(sample.key_expr))
        if i is not None:
            self.alive[i] = sample.kind == zenoh.SampleKind.PUT

    # -- processes -------------------------------------------------------------------------
    def spawn(self, i: int) -> None:
        """Start vehicle ``i``'s agent process (its output to ``auv<i>.log``)."""
        argv = list(self._argv(i))
        if self._log_dir is None:
            self._procs[i] = subprocess.Popen(
                argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
            )
            return
        self._log_dir.mkdir(parents=True, exist_ok=True)
        with open(self._log_dir / f"auv{i + 1}.log", "ab") as log:
            self._procs[i] = subprocess.Popen(
                argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT
            )

    def kill(self, i: int) -> None:
        """SIGKILL vehicle ``i``'s agent process (a crash), and reap it."""
        proc = self._procs[i]
        if proc is not None:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            self._procs[i] = None
        rec = self.records[i]
        rec.cpu_before = rec.cpu_time
        rec.cpu_first = None
        rec.cpu_last = 0.0

    def wait_alive(self, indices: Sequence[int], timeout: float, state: bool = True) -> bool:
        """Wait until every agent in ``indices`` is (or, ``state`` False, is no longer) alive."""
        end = time.monotonic() + timeout
        while any(self.alive[i] != state for i in indices):
            if time.monotonic() > end:
                return False
            if state and any(self._exited(i) for i in indices):
                return False
            time.sleep(0.02)
        return True

    def _exited(self, i: int) -> bool:
        proc = self._procs[i]
        return proc is not None and proc.poll() is not None

    # -- frames ----------------------------------------------------------------------------
    def send_input(self, i: int, payload: bytes) -> None:
        self._inputs[i].put(payload)

    def publish_ros(self, t: float, meas_eta: Any, meas_nu: Any) -> None:
        """The ROS 2 topics of the world: clock and every vehicle's measured state."""
        self._clock.put(encode_clock(t))
        for i, pub in enumerate(self._states):
            pub.put(encode_state(i, t, meas_eta[i], meas_nu[i]))

    def collect(
        self, k: int, expected: set[int], deadline: float | None, answer_timeout: float
    ) -> dict[int, Frame]:
        """Output frames of period ``k`` from the agents in ``expected``.

        With a ``deadline`` (time.monotonic()), waits at most until then (real time); without
        one, until every expected agent answered or died, at most ``answer_timeout`` s per
        wait for one frame (lockstep). An output counts as in time by when it arrived (the
        subscriber's time stamp), not by when this thread reads it: a world that is itself
        descheduled past the deadline still takes the answers that came in time. Outputs
        of earlier periods, or that arrived after the deadline, are late: dropped, counted.
        """
        got: dict[int, Frame] = {}
        waiting = set(expected)
        limit = deadline if deadline is not None else time.monotonic() + answer_timeout
        while waiting:
            waiting = {i for i in waiting if self.alive[i]}
            if not waiting:
                break
            timeout = limit - time.monotonic()
            try:  # past the deadline: only what is queued already
                item = self._outputs.get(timeout=min(timeout, 0.05)) if timeout > 0 else None
                i, payload, received = item or self._outputs.get_nowait()
            except queue.Empty:
                if timeout <= 0:
                    break
                continue
            frame = decode_frame(payload, FrameKind.OUTPUT, i, self.drops)
            if frame is None:
                continue
            if frame.period != k or received > limit * 1e9:
                self.records[i].late += 1
                continue
            got[i] = frame
            waiting.discard(i)
            self._note(i, frame, received)
            if deadline is None:
                limit = time.monotonic() + answer_timeout
        return got

    def _note(self, i: int, frame: Frame, received: int) -> None:
        rec = self.records[i]
        rec.latency_out.append(max(0, received - frame.sent_ns) * 1e-9)
        stats = next((r for r in frame.records if r.type == RecordType.STATS), None)
        if stats is not None and stats.data.shape == (1, len(STATS_FIELDS)):
            rec.latency_in.append(float(stats.data[0, _LATENCY]))
            rec.cpu_last = float(stats.data[0, _CPU])
            if rec.cpu_first is None:
                rec.cpu_first = rec.cpu_last
