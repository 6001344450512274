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

from auvdmpc.comm.channel import AcousticSettings, ChannelKind
from auvdmpc.comm.exchange import CommExchange, CommSettings
from auvdmpc.config import ScenarioError, scenario_from_mapping
from auvdmpc.mpc.safety import (
    Broadcast,
    SafetyAction,
    SafetyLayer,
    SafetyParameters,
    UncertaintyModel,
    brake_plan,
    broadcast_breach,
    motion_bounds,
)
from auvdmpc.mpc.settings import PAPER_DU_V_MAX, PAPER_DU_V_MIN, PAPER_U_V_MAX, PAPER_U_V_MIN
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


def test_braking_that_leaves_the_box_is_not_applied() -> None:
    """The braking backup is applied only when it keeps the broadcast box (A5): the
    receivers' radius of this vehicle rests on it (docs/safety.md)."""
    bounds = motion_bounds(TS, PAPER_DU_V_MIN, PAPER_DU_V_MAX, PAPER_U_V_MIN, PAPER_U_V_MAX, 0.5)
    params = SafetyParameters(3.0, 0.35, 0.35, 0.04, 0.0, 1)
    layer = SafetyLayer(UncertaintyModel(bounds, params, NP), 3.0, 1e-3)
    eta = np.zeros(5)
    v_prev = np.array([1.5, 0.0, 0.0, 0.0, 0.0])
    qp = np.zeros((NP, 5))
    qp[:, 0] = 0.75 * np.arange(1, NP + 1)
    others = np.zeros((1, NP, 3))
    others[0, :, 0] = 12.0
    radii = layer.radii_into(np.empty((1, NP)), np.array([1]), np.zeros(1))
    moving = Broadcast(qp[:, :3].copy(), 0.5, 0.1)  # promised: on at full speed
    choice, v, _ = layer.backup(0.5, eta, v_prev, qp, others, radii, None, moving)
    assert choice.action is SafetyAction.BEST_EFFORT and v is None
    v_b, y_b = np.empty((NP, 5)), np.empty((NP, 5))
    b = bounds
    brake_plan(eta, v_prev, b.du_min, b.du_max, b.u_min, b.u_max, b.Ts, v_b, y_b)
    stopping = Broadcast(y_b[:, :3].copy(), 0.5, 0.1)  # promised: braking
    assert broadcast_breach(y_b, stopping) == 0.0
    choice, v, _ = layer.backup(0.5, eta, v_prev, qp, others, radii, None, stopping)
    assert choice.action is SafetyAction.BRAKE and v is not None
