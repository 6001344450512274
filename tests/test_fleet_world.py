"""The world's closed loop (auvdmpc.fleet.world) with in-process links: the agents are the
agent processes' own ``OnBoard`` objects, fed the encoded frames, so the whole wire path
runs without Zenoh or processes (fast; tests/test_fleet.py runs the real processes)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("rosbags")

from auvdmpc import builtin_scenario
from auvdmpc.agent import AgentStep
from auvdmpc.comm.codec import SENDER_LEADER, PlanCodec
from auvdmpc.experiments.runner import apply_run_options, run_result, simulate
from auvdmpc.fleet.links import AgentRecord
from auvdmpc.fleet.node import OnBoard
from auvdmpc.fleet.protocol import (
    STATS_FIELDS,
    DropCounter,
    Frame,
    FrameKind,
    Record,
    RecordFlag,
    RecordType,
    decode_frame,
    encode_frame,
)
from auvdmpc.fleet.world import FleetOptions, MissPolicy, Mode, World
from auvdmpc.mpc.qp import qp_status_code
from auvdmpc.network import Commitment
from auvdmpc.sim.build import build_setup

pytestmark = pytest.mark.timeout(900)

WALL_TIMES = {"qp_time", "controller_time"}


class LoopbackLinks:
    """FleetLinks' interface with the agents in this process.

    ``silent_from[i] = k``: agent i stays alive but answers nothing from period k on;
    ``gone_from[i] = k``: agent i's liveliness token is gone from period k on.
    """

    def __init__(self, scenario, silent_from=None, gone_from=None, late_in=None):
        self.n = scenario.n_auv
        self.onboard = [OnBoard(build_setup(scenario), i, ros_topics=False) for i in range(self.n)]
        self.records = [AgentRecord() for _ in range(self.n)]
        self.drops = DropCounter()
        self.alive = [True] * self.n
        self.silent_from = silent_from or {}
        self.gone_from = gone_from or {}
        self.late_in = late_in or {}
        """``late_in[i]``: periods in which agent i steps but its answer comes too late."""
        self.outputs = {}
        """(vehicle, period) -> every output frame the agents produced."""
        self.inputs = {}
        """(vehicle, period) -> every input frame the world sent."""
        self._replies = {}

    def send_input(self, i, payload):
        frame = decode_frame(payload, FrameKind.INPUT, i, DropCounter())
        assert frame is not None
        self.inputs[i, frame.period] = frame
        if frame.period >= self.gone_from.get(i, 1 << 30):
            self.alive[i] = False
            return
        reply = self.onboard[i].handle(frame, 0.0)
        if reply is None:
            return
        reply = decode_frame(encode_frame(reply), FrameKind.OUTPUT, i, DropCounter())
        self.outputs[i, frame.period] = reply
        late = frame.period in self.late_in.get(i, ())
        if frame.period < self.silent_from.get(i, 1 << 30) and not late:
            self._replies[i] = reply

    def publish_ros(self, t, meas_eta, meas_nu):
        pass

    def collect(self, k, expected, deadline, answer_timeout):
        got = {i: f for i, f in self._replies.items() if i in expected and f.period == k}
        self._replies = {}
        return got


def _world(scenario, links, mode=Mode.LOCKSTEP, on_miss=MissPolicy.SCHEDULE):
    setup = build_setup(scenario)
    opts = FleetOptions(mode=mode, speed=1e6, on_miss=on_miss)
    logs = World(setup, links, opts).run()
    return run_result(scenario, setup, logs, None)


@pytest.fixture(scope="module")
def scenario():
    return apply_run_options(builtin_scenario("paper"), duration=3.0)


@pytest.fixture(scope="module")
def reference(scenario):
    return simulate(scenario).dataset


def test_the_wire_path_reproduces_the_in_process_run(scenario, reference):
    run = _world(scenario, LoopbackLinks(scenario))
    assert run.complete
    for name in reference.data_vars:
        if name not in WALL_TIMES:
            np.testing.assert_array_equal(run.dataset[name].values, reference[name].values, name)


def test_a_missed_deadline_holds_the_previous_force(scenario):
    links = LoopbackLinks(scenario, silent_from={1: 2})
    run = _world(scenario, links, Mode.REALTIME, MissPolicy.HOLD)
    assert run.complete
    ds = run.dataset
    t = ds["time"].values
    tau = ds["tau"].values[:, 1]
    held = tau[t >= 1.0]
    assert np.all(held == tau[(t >= 0.5) & (t < 1.0)][0])  # period 1's force, held
    assert links.records[1].deadline_misses == scenario.n_periods - 2
    assert links.records[0].deadline_misses == 0
    # its estimates stop arriving too: held, counted, never NaN
    assert links.records[1].estimates_held > 0
    assert np.isfinite(ds["tau_d_hat_all"].values).all()


def _record(frame, rtype):
    return next(r for r in frame.records if r.type == rtype)


#: Agent 1 steps in periods 4 and 5, but its answers come too late (docs/protocol.md
#: "Deadline misses"); it answers in time again from period 6.
LATE = {1: (4, 5)}


@pytest.fixture(scope="module")
def late_scenario():
    return apply_run_options(builtin_scenario("paper"), duration=5.0)


@pytest.fixture(scope="module")
def late_run(late_scenario):
    links = LoopbackLinks(late_scenario, late_in=LATE)
    run = _world(late_scenario, links, Mode.REALTIME)
    return links, run


def test_a_missed_period_flies_the_force_schedule_of_the_last_answer_used(late_scenario, late_run):
    """In the periods it missed, the plant of AUV 2 gets the forces its answer of period 3
    planned for them (its SCHEDULE: tau(4|3), tau(5|3)), not its late answers' nor the
    held tau(3); the others are untouched."""
    links, run = late_run
    assert run.complete
    assert links.records[1].deadline_misses == 2
    assert links.records[1].scheduled_periods == 2
    assert sum(r.deadline_misses for r in links.records) == 2
    ds = run.dataset
    t, tau = ds["time"].values, ds["tau"].values[:, 1]
    Ts = late_scenario.controller_period
    schedule = _record(links.outputs[1, 3], RecordType.SCHEDULE).data
    n_inner = late_scenario.inner.Np
    assert schedule.shape == (n_inner - 1, 5)
    for row, k in enumerate(LATE[1]):
        in_k = (t >= k * Ts - 1e-9) & (t < (k + 1) * Ts - 1e-9)
        np.testing.assert_array_equal(tau[in_k], np.repeat(schedule[row : row + 1], in_k.sum(), 0))
        assert not np.array_equal(
            schedule[row], _record(links.outputs[1, k], RecordType.FORCE).data[0]
        )
    # the world tells the agent what it applied and whose answer it last used
    applied = _record(links.inputs[1, 6], RecordType.APPLIED)
    assert applied.stamp == 3
    np.testing.assert_array_equal(applied.data[0], schedule[1])


def test_after_missed_periods_the_agent_goes_on_from_the_plan_it_flew(late_scenario, late_run):
    """At period 6 AUV 2 resumes from its plan of period 3 (the one its neighbours hold),
    not from its late plan of period 5: its tube error (A1, docs/safety.md) is the
    distance of its measured position to y(6|3), read from result.nc and the plan of
    period 3, and within the anchor; its new plan keeps the commitment (A4) to the plan of
    period 3, translated by that re-anchoring."""
    links, run = late_run
    ds = run.dataset
    Ts = late_scenario.controller_period
    row = int(np.searchsorted(ds["time"].values, 6 * Ts - 1e-9))
    p6 = ds["eta"].values[row, 1, :3]
    measured = _record(links.inputs[1, 6], RecordType.MEASUREMENT).data[0, :3]
    plan3 = _record(links.outputs[1, 3], RecordType.PLAN).data
    plan6 = _record(links.outputs[1, 6], RecordType.PLAN).data
    flown = np.linalg.norm(p6 - plan3[2, :3])  # y(6|3): lead 3 of the plan of period 3
    tube = _record(links.outputs[1, 6], RecordType.STATS).data[0, STATS_FIELDS.index("tube_error")]
    assert tube == pytest.approx(np.linalg.norm(measured - plan3[2, :3]), rel=1e-12)
    late5 = _record(links.outputs[1, 5], RecordType.PLAN).data
    assert tube != pytest.approx(np.linalg.norm(measured - late5[0, :3]))
    col = late_scenario.outer.collision
    assert flown <= col.anchor
    # A4: lead-l sample within w l per axis of the same sample of the plan flown (period 3)
    setup = build_setup(late_scenario)
    w = setup.agents[1].outer.safety.model.commitment_slope
    shift = measured - plan3[2, :3]
    horizon = plan3.shape[0]
    for lead in range(1, horizon):
        same = plan3[min(lead + 2, horizon - 1), :3] + shift  # y(6+l|3), re-anchored
        assert np.abs(plan6[lead - 1, :3] - same).max() <= w * lead + 1e-6, lead


def test_the_single_loop_flies_its_schedule_and_resumes_from_it():
    """Scheme (c): the schedule is the single loop's force plan, and the resumed tube
    error is the measured distance to the plan of the last answer used."""
    sc = apply_run_options(builtin_scenario("paper"), duration=5.0, scheme="c")
    links = LoopbackLinks(sc, late_in=LATE)
    run = _world(sc, links, Mode.REALTIME)
    assert run.complete and links.records[1].scheduled_periods == 2
    schedule = _record(links.outputs[1, 3], RecordType.SCHEDULE).data
    assert schedule.shape == (build_setup(sc).agents[1].single.settings.Np - 1, 5)
    np.testing.assert_array_equal(
        _record(links.inputs[1, 6], RecordType.APPLIED).data[0], schedule[1]
    )
    measured = _record(links.inputs[1, 6], RecordType.MEASUREMENT).data[0, :3]
    plan3 = _record(links.outputs[1, 3], RecordType.PLAN).data
    tube = _record(links.outputs[1, 6], RecordType.STATS).data[0, STATS_FIELDS.index("tube_error")]
    assert tube == pytest.approx(np.linalg.norm(measured - plan3[2, :3]), rel=1e-12)


def test_lockstep_answers_apply_no_schedule(scenario):
    """In lockstep every answer is used: the APPLIED record names the previous period and
    carries the agent's own force, so nothing resumes (the wire path stays exact)."""
    links = LoopbackLinks(scenario)
    _world(scenario, links)
    for (i, k), frame in links.inputs.items():
        if k == 0:
            assert all(r.type != RecordType.APPLIED for r in frame.records)
            continue
        applied = _record(frame, RecordType.APPLIED)
        assert applied.stamp == k - 1
        force = _record(links.outputs[i, k - 1], RecordType.FORCE).data
        np.testing.assert_array_equal(applied.data, force)
    assert sum(r.scheduled_periods for r in links.records) == 0


@pytest.mark.parametrize(("shape", "stamp"), [((1, 5), 7), ((1, 5), -2), ((2, 5), 1), ((1, 4), 1)])
def test_a_malformed_applied_record_is_dropped_and_counted(scenario, shape, stamp):
    """APPLIED must be 1 x 5 with a stamp -1..k-1: otherwise the record is ignored and
    counted (``input:garbage``) and the agent still answers with a force."""
    onboard = OnBoard(build_setup(scenario), 0, ros_topics=False)
    links = LoopbackLinks(scenario)
    _world(apply_run_options(scenario, duration=1.0), links)
    frame = links.inputs[0, 1]
    bad = Record(RecordType.APPLIED, np.zeros(shape), 0, stamp)
    records = tuple(bad if r.type == RecordType.APPLIED else r for r in frame.records)
    onboard.handle(links.inputs[0, 0], 0.0)
    reply = onboard.handle(Frame(FrameKind.INPUT, 0, 1, records), 0.0)
    assert onboard.drops.counts == {"input:garbage": 1}
    assert any(r.type == RecordType.FORCE for r in reply.records)


def test_a_lost_agent_makes_a_stopped_vehicle(scenario):
    links = LoopbackLinks(scenario, gone_from={2: 3})
    run = _world(scenario, links)
    assert run.complete
    t = run.dataset["time"].values
    tau = run.dataset["tau"].values
    assert np.all(tau[t >= 1.5, 2] == 0.0)
    assert np.all(np.abs(tau[t >= 1.5][:, [0, 1, 3]]).sum(axis=2) > 0)
    assert links.records[2].stopped_periods == scenario.n_periods - 3
    assert [e for e, _ in links.records[2].events] == ["lost"]


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["fleet", "paper", "--out", "x", "--kill", "9@5"], "kill"),
        (["fleet", "paper", "--out", "x", "--kill", "two@5"], "AUV@TIME"),
        (["fleet", "paper", "--out", "x", "--speed", "2"], "--speed"),
        (["fleet", "paper", "--out", "x", "--realtime", "--speed", "0"], "speed"),
        (["fleet", "paper", "--out", "x", "--listen", "udp/1:2"], "endpoint"),
        (["fleet", "paper", "--out", "x", "--fleet", "a/b"], "fleet"),
        (["agent", "paper", "--auv", "5", "--connect", "tcp/127.0.0.1:7447"], "--auv"),
    ],
)
def test_bad_fleet_arguments_are_one_line_usage_errors(argv, words, tmp_path, capsys, monkeypatch):
    from auvdmpc.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and words in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(
    "name",
    [
        "faults/sensor_noise",
        "faults/comm_delay",
        "faults/qp_failure",
        "faults/vehicle_stop",
        "navigation/usbl_dvl",
    ],
)
def test_faulty_scenarios_through_the_wire_equal_the_in_process_run(name):
    """Sensor noise (the observers start from the first noisy measurement), link delays
    (the world's exchange), QP failures and stops (the agents' fault schedule), and the
    navigation filter (the world's; each agent gets its collision margin)."""
    from pathlib import Path

    from auvdmpc.config import load_scenario

    path = Path(__file__).resolve().parents[1] / "examples" / f"{name}.yaml"
    scenario = apply_run_options(load_scenario(path), duration=60.0)
    reference = simulate(scenario).dataset
    run = _world(scenario, LoopbackLinks(scenario))
    for var in reference.data_vars:
        if var not in WALL_TIMES:
            np.testing.assert_array_equal(run.dataset[var].values, reference[var].values, var)


def _assert_equal_logs(run, reference):
    for var in reference.data_vars:
        if var not in WALL_TIMES:
            np.testing.assert_array_equal(run.dataset[var].values, reference[var].values, var)


@pytest.mark.parametrize("scheme", ["a", "c"])
@pytest.mark.parametrize("form", ["midpoint", "robust"])
def test_each_collision_form_through_the_wire_equals_the_in_process_run(form, scheme):
    """The safety layer's logs (safety_backup, tube_error) come back over the wire too (in
    the first periods of the paper scenario its backup acts, so the check can fail), and
    so do the logged plans (output.plans)."""
    from auvdmpc.config import with_overrides

    scenario = apply_run_options(
        with_overrides(
            builtin_scenario("paper"), {"outer.collision.form": form, "output.plans": True}
        ),
        duration=5.0,
        scheme=scheme,
    )
    reference = simulate(scenario).dataset
    if form == "robust":
        assert (reference["safety_backup"].values > 0).any()
        assert np.isfinite(reference["tube_error"].values).any()
    assert np.isfinite(reference["plan"].values).all()
    _assert_equal_logs(_world(scenario, LoopbackLinks(scenario)), reference)


class RecordSpy(LoopbackLinks):
    """LoopbackLinks that counts the record types of the input frames it carries."""

    def __init__(self, scenario):
        super().__init__(scenario)
        self.types = Counter()

    def send_input(self, i, payload):
        frame = decode_frame(payload, FrameKind.INPUT, i, DropCounter())
        self.types.update(r.type for r in frame.records)
        super().send_input(i, payload)


@pytest.mark.parametrize(
    ("name", "crossing"),
    [
        ("navigation/usbl_dvl", {RecordType.BOUNDS}),
        ("comm/event_triggered", {RecordType.BOUNDS, RecordType.COMMITMENTS}),
        (
            "comm/acoustic_500bps",
            {RecordType.BOUNDS, RecordType.COMMITMENTS, RecordType.LINKS, RecordType.BROADCAST},
        ),
    ],
)
def test_declared_position_bounds_cross_the_wire(name, crossing):
    """Robust rows widen by every received plan's position_bound (the sender's navigation
    margin, the trigger's threshold: BOUNDS) and are capped by the senders' broadcast
    commitments (the event trigger's promise, the acoustic ``comm.commitment``:
    COMMITMENTS, LINKS), and the vehicle keeps its own (BROADCAST): all cross the wire."""
    scenario = _example(name, 10.0, **{"outer.collision.form": "robust"})
    reference = simulate(scenario).dataset
    assert (reference["n_ca_constraints"].values > 0).any()
    links = RecordSpy(scenario)
    _assert_equal_logs(_world(scenario, links), reference)
    assert {t for t in crossing if links.types[t] == 0} == set()
    assert all(not o.drops.counts for o in links.onboard)
    if RecordType.BROADCAST in crossing:  # the box was kept and logged on board
        assert np.isfinite(reference["broadcast_breach"].values).any()


def _commitment_frame(horizon, commitments=None, links=None, broadcast=None, k=2):
    """Vehicle 0's input of period k: a neighbour's plan (1), two proximity plans (2, 3)
    and the given COMMITMENTS and LINKS data and BROADCAST record."""
    plan = np.zeros((horizon, 5))
    records = [
        Record(RecordType.MEASUREMENT, np.zeros((1, 10)), 0, k),
        Record(RecordType.PLAN, plan, 1, -1, RecordFlag.NEIGHBOUR | RecordFlag.ACTIVE),
        Record(RecordType.PLAN, plan + 3.0, 2, -1, RecordFlag.NEAR | RecordFlag.ACTIVE),
        Record(RecordType.PLAN, plan - 3.0, 3, -1, RecordFlag.NEAR | RecordFlag.ACTIVE),
    ]
    if commitments is not None:
        records.append(Record(RecordType.COMMITMENTS, np.array(commitments, float), 0, k))
    if links is not None:
        records.append(Record(RecordType.LINKS, np.array(links, float), 0, k))
    if broadcast is not None:
        records.append(broadcast)
    return Frame(FrameKind.INPUT, 0, k, tuple(records))


#: A valid COMMITMENTS and LINKS pair for _commitment_frame: vehicle 2's promise with two
#: links, vehicle 3's unknown.
GOOD_COMMITMENTS = [[2, 1, 0.9, 0.5, 0.1, 1, 2, 2], [3, 0, 0, 0, 0, 0, 0, 0]]
GOOD_LINKS = [[0], [2]]


def _broadcast(horizon, stamp=1, box=(0.5, 0.1, 3, 0.2, 4), sender=0):
    """A BROADCAST record: vehicle ``sender``'s plan of period ``stamp`` (all ones)."""
    return Record(RecordType.BROADCAST, np.vstack([box, np.ones((horizon, 5))]), sender, stamp)


def _answer(scenario, frame):
    onboard = OnBoard(build_setup(scenario), 0, ros_topics=False)
    reply = onboard.handle(frame, 0.0)
    assert reply is not None
    return onboard, any(r.type == RecordType.FORCE for r in reply.records)


def test_valid_commitments_are_handed_to_the_agent(scenario):
    """The positive control of the refusals below: a frame with valid COMMITMENTS, LINKS
    and BROADCAST is stepped, and the agent gets exactly the commitments and reference."""
    H = build_setup(scenario).horizon
    onboard = OnBoard(build_setup(scenario), 0, ros_topics=False)
    got = []
    step = onboard.agent.step
    onboard.agent.step = lambda *a: got.append(a[6:]) or step(*a)
    frame = _commitment_frame(H, GOOD_COMMITMENTS, GOOD_LINKS, _broadcast(H))
    reply = onboard.handle(frame, 0.0)
    assert any(r.type == RecordType.FORCE for r in reply.records)
    assert not onboard.drops.counts
    ((commitments, box),) = got
    assert commitments == [Commitment(0.9, (0, 2), 0.5, 0.1, True, 2), None]
    reference = box.message
    assert (reference.sender, reference.stamp, box.delta, box.growth) == (0, 1, 0.5, 0.1)
    assert (box.hold, box.reserve, box.flat) == (3, 0.2, 4)
    np.testing.assert_array_equal(reference.y_plan, np.ones((H, 5)))


@pytest.mark.parametrize(
    "how",
    [
        "one_row_for_two_plans",
        "other_sender",
        "known_not_0_or_1",
        "negative_width",
        "unknown_with_values",
        "more_links_than_rows",
        "links_left_over",
        "fractional_link",
        "link_older_than_the_run",
        "links_without_commitments",
        "broadcast_of_another_length",
        "broadcast_of_another_vehicle",
        "broadcast_from_the_future",
        "broadcast_negative_delta",
        "broadcast_fractional_hold",
        "broadcast_no_flat_lead",
        "fractional_flat",
    ],
)
def test_commitments_that_do_not_match_the_plans_are_refused(scenario, how):
    """COMMITMENTS must give one row per NEAR plan with its sender, 0/1 flags, widths >= 0
    and link counts that use up the LINKS rows (integer ages 0..k); BROADCAST must be the
    vehicle's own plan of Np samples of a period <= k with a box >= 0: otherwise the frame
    is counted as garbage and answered without a force (the world counts a miss)."""
    H = build_setup(scenario).horizon
    rows, links, bcast = [list(r) for r in GOOD_COMMITMENTS], list(GOOD_LINKS), None
    if how == "one_row_for_two_plans":
        rows = rows[:1]
    elif how == "other_sender":
        rows[1][0] = 1
    elif how == "known_not_0_or_1":
        rows[0][1] = 0.5
    elif how == "negative_width":
        rows[0][2] = -0.1
    elif how == "unknown_with_values":
        rows[1][3] = 0.5
    elif how == "more_links_than_rows":
        rows[0][6] = 3
    elif how == "links_left_over":
        links = [[0], [2], [1]]
    elif how == "fractional_link":
        links = [[0], [1.5]]
    elif how == "link_older_than_the_run":
        links = [[0], [3]]
    elif how == "links_without_commitments":
        rows = None
    elif how == "fractional_flat":
        rows[0][7] = 2.5
    elif how.startswith("broadcast"):
        bcast = {
            "broadcast_of_another_length": _broadcast(H)._replace(data=np.ones((H, 5))),
            "broadcast_of_another_vehicle": _broadcast(H, sender=1),
            "broadcast_from_the_future": _broadcast(H, stamp=3),
            "broadcast_negative_delta": _broadcast(H, box=(-0.5, 0.1, 0, 0, 2)),
            "broadcast_fractional_hold": _broadcast(H, box=(0.5, 0.1, 1.5, 0, 2)),
            "broadcast_no_flat_lead": _broadcast(H, box=(0.5, 0.1, 1, 0, 0)),
        }[how]
    frame = _commitment_frame(H, rows, links, bcast)
    onboard, answered = _answer(scenario, frame)
    assert not answered
    assert onboard.drops.counts["input:garbage"] == 1
    assert onboard.periods == 0


_VALUES = st.sampled_from([-1.0, 0.0, 0.5, 1.0, 2.0, 3.0])


@settings(max_examples=60, deadline=None)
@given(
    rows=st.lists(st.lists(_VALUES, min_size=8, max_size=8), min_size=1, max_size=3),
    links=st.none() | st.lists(st.lists(_VALUES, min_size=1, max_size=1), max_size=4),
)
def test_fuzz_commitments_are_stepped_or_refused_never_raise(scenario, rows, links):
    """Any COMMITMENTS and LINKS data: the frame is stepped (only if every row is valid)
    or refused and counted; nothing raises."""
    H = build_setup(scenario).horizon
    rows[0][:2] = [2, 1]  # a known commitment: a valid one needs these, make them likely
    onboard, answered = _answer(scenario, _commitment_frame(H, rows, links or None))
    assert answered == (not onboard.drops.counts)
    assert onboard.drops.counts["input:garbage"] == (0 if answered else 1)
    if answered:
        assert len(rows) == 2 and [r[0] for r in rows] == [2, 3]


@pytest.mark.parametrize("bounds", [[[0.5]], [[0.5, 0.5, 0.5]], [[-1.0, 0.0]]])
def test_bounds_that_do_not_match_the_plans_are_refused(scenario, bounds):
    """A BOUNDS record must give one bound >= 0 per PLAN record: otherwise the frame is
    counted as garbage and answered without a force (the world counts a miss)."""
    onboard = OnBoard(build_setup(scenario), 0, ros_topics=False)
    plan = np.zeros((build_setup(scenario).horizon, 5))
    meas = np.zeros((1, 10))
    records = (
        Record(RecordType.MEASUREMENT, meas, 0, 0),
        Record(RecordType.PLAN, plan, 1, -1, RecordFlag.NEIGHBOUR | RecordFlag.ACTIVE),
        Record(RecordType.PLAN, plan, 2, -1, RecordFlag.NEAR | RecordFlag.ACTIVE),
        Record(RecordType.BOUNDS, np.array(bounds), 0, 0),
    )
    reply = onboard.handle(Frame(FrameKind.INPUT, 0, 0, records), 0.0)
    assert reply is not None
    assert all(r.type != RecordType.FORCE for r in reply.records)
    assert onboard.drops.counts["input:garbage"] == 1
    assert onboard.periods == 0


class CodedSpy(LoopbackLinks):
    """LoopbackLinks that keeps the codec frames the agents send and those they receive;
    ``tamper(i, k, raw)`` may replace agent i's frame of period k on its way to the world."""

    def __init__(self, scenario, tamper=None):
        super().__init__(scenario)
        self.sent: dict[tuple[int, int], bytes] = {}
        self.received: list[tuple[int, int, bytes]] = []
        self.raw_plans = 0
        self.tamper = tamper

    def send_input(self, i, payload):
        from auvdmpc.fleet.protocol import RecordType

        frame = decode_frame(payload, FrameKind.INPUT, i, DropCounter())
        for r in frame.records:
            if r.type == RecordType.CODED:
                self.received.append((r.sender, r.stamp, r.raw))
            elif r.type == RecordType.PLAN and r.sender >= 0 and r.stamp >= 0:
                self.raw_plans += 1
        super().send_input(i, payload)
        reply = self._replies.get(i)
        if reply is None or reply.period != frame.period:
            return
        records = []
        for r in reply.records:
            if r.type == RecordType.CODED:
                self.sent[(r.sender, r.stamp)] = r.raw
                if self.tamper is not None:
                    r = r._replace(raw=self.tamper(i, r.stamp, r.raw))
            records.append(r)
        self._replies[i] = reply._replace(records=tuple(records))


def _example(name, duration, **overrides):
    from pathlib import Path

    from auvdmpc.config import load_scenario, with_overrides

    path = Path(__file__).resolve().parents[1] / "examples" / f"{name}.yaml"
    return apply_run_options(with_overrides(load_scenario(path), overrides), duration=duration)


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("comm/acoustic_500bps", {}),
        (
            "comm/acoustic_500bps",
            {
                "comm.acoustic.surface_node": True,
                "scheme": "c",
                "comm.commitment": 0.0,  # (c) keeps no broadcast box
                "comm.commitment_reserve": 0.0,
            },
        ),
        ("comm/acoustic_80bps", {"outer.collision.form": "robust"}),
        ("comm/event_triggered", {"comm.encode": True}),
    ],
)
def test_coded_plans_cross_the_wire_as_the_codec_frames_the_agents_sent(name, overrides):
    """On a coded link the agents' modems send codec frames, the world's channel (the
    simulator's CommExchange) carries those very bytes, and every receiver decodes them
    itself: no vehicle's plan crosses as float64, and the run (bytes_sent and the other
    link counters included) equals the in-process one."""
    scenario = _example(name, 20.0, **overrides)
    reference = simulate(scenario).dataset
    links = CodedSpy(scenario)
    setup = build_setup(scenario)
    codec = setup.exchange.codec
    own_encodings = []  # the world's channel encodes no vehicle's plan itself
    encode = codec.encode_decoded
    codec.encode_decoded = lambda j, *a: own_encodings.append(j) or encode(j, *a)
    logs = World(setup, links, FleetOptions()).run()
    _assert_equal_logs(run_result(scenario, setup, logs, None), reference)
    assert all(j == SENDER_LEADER for j in own_encodings)
    assert reference["bytes_sent"].values.sum() > 0
    assert links.raw_plans == 0 and links.received
    for sender, stamp, raw in links.received:
        if sender >= 0:
            assert links.sent[(sender, stamp)] == raw
    assert all(not o.drops.counts for o in links.onboard)


@pytest.mark.parametrize("how", ["bit_flip", "other_plan"])
def test_a_bad_codec_frame_from_an_agent_is_dropped(how):
    """A frame that does not decode, or decodes to another plan than the agent reports,
    is refused: counted, and that period counts as a miss (the force is held)."""
    scenario = _example("comm/acoustic_500bps", 3.0)
    codec = PlanCodec(scenario.outer.Np)

    def tamper(i, k, raw):
        if i != 1 or k != 2:
            return raw
        if how == "bit_flip":
            return bytes([raw[0], raw[1] ^ 0x10, *raw[2:]])
        return codec.encode(i, k, np.zeros((scenario.outer.Np, 5)))

    links = CodedSpy(scenario, tamper)
    setup = build_setup(scenario)
    world = World(setup, links, FleetOptions())
    world.run()
    assert world.links.drops.counts["output:garbage"] == 1
    assert links.records[1].deadline_misses == 1
    assert links.records[0].deadline_misses == 0


def test_an_output_is_in_time_by_when_it_arrived_not_when_it_is_read():
    """Real time: a world that reads its queue after the deadline (it was descheduled)
    still takes the outputs that arrived before it; one that arrived after is late."""
    import time

    from auvdmpc.fleet.links import FleetLinks
    from auvdmpc.fleet.protocol import Frame, Record, RecordType

    links = FleetLinks(2, "t", "tcp/127.0.0.1:1", lambda i: [])
    links.alive = [True, True]
    deadline = time.monotonic() - 0.5  # already past when the world gets to read
    for i, arrived in ((0, deadline - 0.01), (1, deadline + 0.01)):
        out = Frame(FrameKind.OUTPUT, i, 7, (Record(RecordType.FORCE, np.zeros((1, 5)), i, 7),))
        links._outputs.put((i, encode_frame(out), int(arrived * 1e9)))
    got = links.collect(7, {0, 1}, deadline, 60.0)
    assert sorted(got) == [0]
    assert [r.late for r in links.records] == [0, 1]


def _step_of_stats(columns: dict[str, float], horizon: int = 20) -> AgentStep | None:
    """What the world reads from an output of AUV 3 at period 7 whose STATS record holds
    ``columns`` (every other column 0), with a force and a plan of the right shapes."""
    from auvdmpc.fleet.world import step_of

    row = np.zeros((1, len(STATS_FIELDS)))
    for name, value in columns.items():
        row[0, STATS_FIELDS.index(name)] = value
    records = (
        Record(RecordType.FORCE, np.zeros((1, 5)), 2, 7),
        Record(RecordType.PLAN, np.zeros((horizon, 5)), 2, 7),
        Record(RecordType.STATS, row, 2, 7),
    )
    return step_of(Frame(FrameKind.OUTPUT, 2, 7, records), horizon)


@pytest.mark.parametrize("action", [0.0, 4.0, 5.0, -1.0, 1.5, float("nan"), 1e300])
def test_an_output_reports_only_a_safety_action_result_nc_can_log(action: float) -> None:
    """A STATS record's safety action must be one of SafetyAction's codes (braking out of
    the box, 4, included): anything else makes the output malformed (the world flies the
    period as a missed one, counted), never a crash (int(nan)) or a garbage code in
    result.nc."""
    step = _step_of_stats({"safety_action": action})
    if action in (0.0, 4.0):
        assert step is not None and step.safety_action == int(action)
    else:
        assert step is None


@pytest.mark.parametrize("code", [0.0, 1.0, 2.0, 3.0, -1.0, 0.5, float("nan")])
def test_an_output_reports_only_a_qp_status_result_nc_can_log(code: float) -> None:
    """A loop that ran reports its QpStatus code (0 fallback, 1 solved, 2 solved at the
    relaxed tolerance), which the world logs as the in-process run would; any other value
    makes the output malformed, as a bad safety action does."""
    step = _step_of_stats({"outer_present": 1.0, "outer_qp_status": code})
    if code not in (0.0, 1.0, 2.0):
        assert step is None
        return
    assert step is not None and step.outer_stats is not None and step.inner_stats is None
    assert qp_status_code(step.outer_stats) == int(code)
