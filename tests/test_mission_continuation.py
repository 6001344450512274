"""Plans continued along the mission past their end (docs/communication.md "Extrapolation
along the mission") and the broadcast box the braking backup keeps (docs/safety.md
"Broadcast commitment"), against independent references: a plan in its formation slot is
continued in it, the blend by a hand loop, the receivers' proximity search against the
agents' own continuation, and closed loops over an 80 bit/s link whose distances and
errors are read from result.nc."""

from __future__ import annotations

import math

import numpy as np
import pytest

import auvdmpc
from auvdmpc.comm.channel import AcousticSettings, ChannelKind
from auvdmpc.comm.exchange import CommExchange, CommSettings
from auvdmpc.config import ScenarioError, scenario_from_mapping
from auvdmpc.mpc.broadcast import Broadcast, box_widths, broadcast_breach, broadcast_widths
from auvdmpc.mpc.settings import PAPER_DU_V_MAX, PAPER_DU_V_MIN
from auvdmpc.network import (
    MISSION_BLEND_SHARE,
    Message,
    mission_track,
    shift_plan,
    shift_plan_along,
)

NP = 20
TS = 0.5


def _helix(n: int) -> np.ndarray:
    """eta_r(p T_s) of the paper's helix (eq. (66)), p = 0..n-1, psi unwrapped."""
    t = np.arange(n) * TS
    w, r = 0.015707963267948967, 30.0
    out = np.zeros((n, 5))
    out[:, 0] = r * np.cos(w * t)
    out[:, 1] = r * np.sin(w * t)
    out[:, 2] = -3.0 - 0.05 * t
    out[:, 4] = w * t + math.pi / 2
    return out


GRID = _helix(400)
TRACK = mission_track(GRID, np.array(PAPER_DU_V_MIN), np.array(PAPER_DU_V_MAX), TS)


def test_the_blend_is_half_the_smallest_increment_per_period() -> None:
    assert TRACK.blend == pytest.approx(MISSION_BLEND_SHARE * 0.1 * TS)  # sway: 0.1 m/s
    assert not TRACK.grid.flags.writeable
    with pytest.raises(ValueError, match="du_min, du_max, Ts"):
        mission_track(GRID, np.zeros(5), np.zeros(5), TS)
    with pytest.raises(ValueError, match="grid"):
        mission_track(GRID[:1], np.array(PAPER_DU_V_MIN), np.array(PAPER_DU_V_MAX), TS)


def test_a_plan_in_its_slot_is_continued_in_it() -> None:
    """A plan that is the mission plus a constant offset (a vehicle in formation) is
    continued by the mission plus the same offset, however old: what it will fly."""
    offset = np.array([5.0, -2.0, 1.0, 0.0, 0.0])
    s = 30
    plan = GRID[s + 1 : s + 1 + NP] + offset
    for steps in (0, 1, 5, NP, NP + 17, 3 * NP):
        got = shift_plan_along(np.empty((NP, 5)), plan, s, steps, TRACK)
        k = s + steps
        np.testing.assert_allclose(got, GRID[k + 1 : k + 1 + NP] + offset, atol=1e-12)


def test_within_the_plan_it_is_the_plain_shift() -> None:
    rng = np.random.default_rng(0)
    plan = np.cumsum(rng.normal(size=(NP, 5)), axis=0)
    for steps in range(NP):
        got = shift_plan_along(np.empty((NP, 3)), plan, 10, steps, TRACK)
        keep = NP - steps
        np.testing.assert_array_equal(got[:keep], shift_plan(plan, steps)[:keep, :3])


def test_the_relative_velocity_blends_out_at_the_blend_rate() -> None:
    """A plan leaving its slot at 1 m/s: past its end its displacement per period relative
    to the mission shrinks by ``blend`` per period (a hand loop), then it moves with the
    mission at a fixed distance from where it ended."""
    s = 50
    d = np.array([0.3, 0.4, 0.0])  # m per period relative to the mission: 1 m/s
    plan = GRID[s + 1 : s + 1 + NP].copy()
    plan[:, :3] += np.arange(1, NP + 1)[:, None] * d
    steps = 3 * NP
    got = shift_plan_along(np.empty((NP, 5)), plan, s, steps, TRACK)
    end = s + NP
    offset = plan[-1, :3] - GRID[end, :3]
    expected = np.empty((NP, 3))
    for m in range(NP):
        past = m + steps - (NP - 1)
        extra = sum(max(0.0, 1.0 - i * TRACK.blend / 0.5) * d for i in range(1, past + 1))
        expected[m] = GRID[end + past, :3] + offset + extra
    np.testing.assert_allclose(got[:, :3], expected, atol=1e-12)
    # the continuation's velocity changes by at most the blend per period (plus the
    # mission's own turning): a vehicle can fly it
    full = np.vstack([plan[:, :3], shift_plan_along(np.empty((NP, 3)), plan, s, NP, TRACK)])
    rel = full - GRID[s + 1 : s + 1 + 2 * NP, :3]
    acc = np.linalg.norm(np.diff(rel, 2, axis=0), axis=1)
    assert acc.max() <= TRACK.blend + 1e-12


def test_linear_and_hold_still_need_no_mission() -> None:
    with pytest.raises(ValueError, match="mission"):
        shift_plan(np.zeros((NP, 5)), 3, "mission")  # type: ignore[arg-type]


def test_mission_with_an_event_trigger_is_rejected() -> None:
    with pytest.raises(ScenarioError, match=r"faults\.comm\.stale_extrapolation"):
        scenario_from_mapping(
            {
                "name": "x",
                "comm": {"trigger": {"threshold": 0.3}},
                "faults": {"comm": {"stale_extrapolation": "mission"}},
            }
        )


def test_proximity_search_compares_the_agents_continuation() -> None:
    """Receiver 0 holds a plan of AUV 1, 2 m beside 0's slot on the mission, that ended
    180 periods (90 s, a quarter turn of the helix) ago: continued along the mission it is
    2 m from 0's own plan (a candidate); continued linearly it is far off the helix (not
    one). The distance the search tests is that of the agents' own continuation."""
    settings = CommSettings(kind=ChannelKind.ACOUSTIC, acoustic=AcousticSettings(bit_rate=80.0))
    s, now = 10, 210
    own = GRID[now : now + NP].copy()  # 0's newest plan, of period now - 1
    other = GRID[s + 1 : s + 1 + NP].copy()
    other[:, 0] += 2.0
    copy = shift_plan_along(np.empty((NP, 3)), other, s, now - s, TRACK)
    np.testing.assert_allclose(copy, GRID[now + 1 : now + 1 + NP, :3] + [2.0, 0.0, 0.0])
    linear = shift_plan(other, now - s, "linear")[:, :3]
    assert np.linalg.norm(shift_plan(own, 1)[:, :3] - linear, axis=1).min() > 20.0
    for track, found in ((TRACK, True), (None, False)):
        ex = CommExchange(2, np.zeros((2, 2)), settings, TS, NP, mission=track)
        ex.post([Message(0, -1, own), Message(1, -1, other)])  # held everywhere
        ex._held_stamp[:] = s  # as if 0 held 1's plan of period s (and 1 held 0's)
        ex._now = now
        got = ex.proximity_candidates(6.0)
        assert (1 in got[0].tolist()) is found


def test_a_sample_keeps_one_box_until_the_next_broadcast() -> None:
    """With ``hold`` periods to the next broadcast, lead l's width is the funnel's at lead
    l - hold (at least lead 2): the same sample has the same box next period (one lead
    nearer, one period less to wait), so the previous plan shifted keeps it; at the
    broadcast (hold 0) the box is the funnel, flat up to ``flat``."""
    ref = np.zeros((NP, 3))
    funnel = broadcast_widths(0.75, 0.3, NP, 12)
    assert (funnel[:12] == 0.75).all() and funnel[-1] == pytest.approx(0.75 + 0.3 * 8)
    for hold in range(1, 40):
        now = box_widths(Broadcast(ref, 0.75, 0.3, hold, 0.0, 12), NP)
        later = box_widths(Broadcast(ref, 0.75, 0.3, hold - 1, 0.0, 12), NP)
        np.testing.assert_array_equal(later[1:-1], now[2:])  # lead l + 1 now -> l later
        assert (now <= funnel + 1e-12).all()
    np.testing.assert_array_equal(box_widths(Broadcast(ref, 0.75, 0.3, 0, 0.0, 12), NP), funnel)
    rng = np.random.default_rng(4)
    for hold in (3, 17, 33):
        box = Broadcast(ref, 0.75, 0.3, hold, 0.25, 12)
        W = box_widths(box, NP)
        plan = rng.uniform(-1.0, 1.0, size=(NP, 3)) * (W - box.reserve)[:, None]
        assert broadcast_breach(plan, box, reserved=True) == 0.0
        shifted = np.vstack([plan[1:], plan[-1:]])  # the same samples one period later
        nxt = box._replace(hold=hold - 1)
        assert broadcast_breach(shifted[:-1], nxt._replace(reference=ref[:-1])) == 0.0
        # re-anchored by less than the reserve, it still keeps the box itself (A5)
        assert broadcast_breach(shifted[:-1] + 0.24, nxt._replace(reference=ref[:-1])) == 0.0


def test_the_exchange_gives_the_hold_from_the_slots_and_no_box_for_a_first_plan() -> None:
    settings = CommSettings(
        kind=ChannelKind.ACOUSTIC,
        acoustic=AcousticSettings(bit_rate=80.0),
        commitment=0.75,
        commitment_growth=0.3,
        commitment_reserve=0.25,
    )
    ex = CommExchange(4, np.zeros((4, 4)), settings, TS, NP)
    # a 32-byte frame and 64 header bits at 80 bit/s: 4 s, plus 150 m at 1500 m/s; sent up
    # to a period after its own, held the period after its reception: 10 periods in flight
    assert ex.flat == 2 + 1 + math.ceil((4.0 + 0.1) / TS)
    ex._triggers[1].sent(0, np.zeros((NP, 5)))  # a first plan (stamp 0) sent
    assert ex.broadcast_reference(1, 3) is None
    assert ex.commitment(0, 1, 3) is None
    ex._triggers[1].sent(7, np.zeros((NP, 5)))
    for k in (8, 20, 40, 41, 42):
        got = ex.broadcast_reference(1, k)
        assert got is not None and got.message.stamp == 7 and got.flat == ex.flat
        assert (got.delta, got.growth, got.reserve) == (0.75, 0.3, 0.25)
        # the next plan AUV 2 sends: the first stamp >= k with a slot of it in window s + 1
        nxt = next(
            s for s in range(k, k + 80) for _, n in ex.channel.slots((s + 1) * TS, (s + 2) * TS)
            if n == 1
        )  # fmt: skip
        assert got.hold == nxt - k


def test_a_mission_extrapolation_needs_the_mission() -> None:
    from auvdmpc.agent import AgentConfig

    with pytest.raises(ValueError, match="stale_extrapolation"):
        AgentConfig(0, np.zeros(5), (), (), np.zeros((0, 5)), True, "a", "mission")


def test_the_reserve_is_below_the_box() -> None:
    comm = {"channel": "acoustic", "commitment": 0.5, "commitment_reserve": 0.5}
    outer = {"collision": {"form": "robust", "commitment": 0.0}}
    with pytest.raises(ScenarioError, match=r"comm\.commitment_reserve"):
        scenario_from_mapping({"name": "x", "comm": comm, "outer": outer})


def _closest(ds) -> float:
    """The closest pair over a run, from the logged eta of result.nc (not a metric)."""
    pos = ds["eta"].values[..., :3]
    n = pos.shape[1]
    return min(
        float(np.linalg.norm(pos[:, i] - pos[:, j], axis=1).min())
        for i in range(n)
        for j in range(i + 1, n)
    )


@pytest.mark.parametrize(
    ("example", "seed", "duration"),
    [
        # the hardest draws of examples/sweeps/comm_500bps.yaml and comm_80bps.yaml: a pair
        # on a collision course in the start-up, both vehicles' rows infeasible; with
        # braking bound to the box they came to 2.70 m and 2.62 m (docs/safety.md)
        ("acoustic_500bps", 5172012999564375, 14.0),
        ("acoustic_80bps", 1101909712572119, 24.0),
    ],
)
def test_the_hardest_draws_keep_r_s(example: str, seed: int, duration: float, tmp_path) -> None:
    from pathlib import Path

    from auvdmpc.config import load_scenario
    from auvdmpc.experiments.runner import write_run
    from auvdmpc.results import load_result

    root = Path(__file__).resolve().parents[1]
    scenario = load_scenario(root / "examples" / "comm" / f"{example}.yaml")
    run = auvdmpc.simulate(scenario, seed=seed, duration=duration)
    write_run(run, tmp_path)
    ds, _ = load_result(tmp_path)
    assert _closest(ds) >= ds.attrs["r_s"]
    breach = ds["broadcast_breach"].values
    kept = breach[np.isfinite(breach)]
    assert kept.size and run.metrics["broadcast_breaches"] == int((kept > 1e-3).sum())
    if example == "acoustic_80bps":
        assert ds["plan_age"].values.max() > NP  # plans older than their horizon were used


def _grid16_over_1000bps(draw: int):
    """Draw ``draw`` of examples/sweeps/comm_grid16.yaml: 16 AUVs over a 1000 bit/s TDMA
    link, its scheme and seed."""
    from pathlib import Path

    from auvdmpc.config.sweep import load_sweep

    root = Path(__file__).resolve().parents[1]
    sweep = load_sweep(root / "examples" / "sweeps" / "comm_grid16.yaml")
    run = sweep.runs[draw]  # one grid point and one scheme: run i is draw i
    return sweep.scenario_for(run)


def _circle8_over_200bps(seed: int):
    """A random configuration (benchmarks/random_configurations.py): that link with a
    circle of 8 on the figure eight at 200 bit/s, r_s = 2 m, scheme (b)."""
    from auvdmpc.config import with_overrides

    return with_overrides(
        _grid16_over_1000bps(0),
        {
            "seed": seed,
            "scheme": "b",
            "formation.kind": "circle",
            "formation.n_auv": 8,
            "outer.collision.r_s": 2.0,
            "comm.acoustic.bit_rate": 200.0,
        },
    )


@pytest.mark.parametrize(
    ("make", "argument", "duration"),
    [
        # draw 8 of comm_grid16.yaml: AUV 10 braked out of its box, AUV 6's rows trusted
        # the box, 2.10 m at 79.7 s
        (_grid16_over_1000bps, 8, 82.0),
        # both vehicles out of their boxes, both rows holding against the other's box:
        # 1.96 m at 74.6 s
        (_circle8_over_200bps, 326548420178, 78.0),
    ],
    ids=["grid16-1000bps", "circle8-200bps"],
)
def test_a_vehicle_out_of_its_box_answers_for_it(make, argument, duration, tmp_path) -> None:
    """Each vehicle widens its rows by how far its plan left its broadcast box (sqrt(3)
    times the breach): a pair keeps r_s whenever both rows hold, whatever boxes they left
    (docs/safety.md "Broadcast commitment"). Both draws came below r_s
    without it; distances from the logged eta of result.nc."""
    from auvdmpc.experiments.runner import write_run
    from auvdmpc.results import load_result

    run = auvdmpc.simulate(make(argument), duration=duration)
    write_run(run, tmp_path)
    ds, _ = load_result(tmp_path)
    assert _closest(ds) >= ds.attrs["r_s"]
    assert np.nanmax(ds["broadcast_breach"].values) > 1.0  # boxes were left, by metres
