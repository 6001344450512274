"""Plan exchange: shifting (docs/decisions.md "Communication") and the proximity search."""

from __future__ import annotations

import numpy as np
import pytest

from auvdmpc import network
from auvdmpc.network import LinkFaults, Message, PlanExchange, shift_plan, shift_plan_into


def test_shift_plan_moves_forward_and_pads_with_last_sample() -> None:
    plan = np.arange(20.0).reshape(4, 5)
    shifted = shift_plan(plan, 1)
    np.testing.assert_array_equal(shifted[:3], plan[1:])
    np.testing.assert_array_equal(shifted[3], plan[3])
    np.testing.assert_array_equal(shift_plan(plan, 10), np.repeat(plan[-1:], 4, axis=0))
    np.testing.assert_array_equal(shift_plan(plan, 0), plan)
    assert shift_plan(plan, 0) is not plan


def test_shift_plan_rejects_negative_steps() -> None:
    with pytest.raises(ValueError, match="steps"):
        shift_plan(np.zeros((3, 5)), -1)


def test_adjacency_shape_is_checked() -> None:
    with pytest.raises(ValueError, match="adjacency"):
        PlanExchange(3, np.zeros((2, 2)))


def _brute_force(plans: np.ndarray, radius: float) -> list[set[int]]:
    n = plans.shape[0]
    out: list[set[int]] = [set() for _ in range(n)]
    for i in range(n):
        for j in range(n):
            if (
                i != j
                and np.min(np.linalg.norm(plans[i, :, :3] - plans[j, :, :3], axis=1)) < radius
            ):
                out[i].add(j)
    return out


@pytest.mark.parametrize("n", [6, 60])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_proximity_candidates_contain_every_close_pair(seed: int, n: int) -> None:
    """Neither search (all pairs, k-d tree) misses a pair whose plans come within the radius."""
    rng = np.random.default_rng(seed)
    horizon = 20
    start = rng.uniform(0, 80 * (n / 60) ** (1 / 3), size=(n, 3))
    vel = rng.uniform(-1.5, 1.5, size=(n, 3))
    steps = np.arange(1, horizon + 1)[:, None] * 0.5
    plans = np.zeros((n, horizon, 5))
    plans[:, :, :3] = start[:, None, :] + vel[:, None, :] * steps[None]
    ex = PlanExchange(n, np.zeros((n, n)))
    ex.post([Message(i, 0, plans[i]) for i in range(n)])
    cand = ex.proximity_candidates(6.0)
    truth = _brute_force(plans, 6.0)
    for i in range(n):
        assert truth[i] <= set(cand[i].tolist())
        assert i not in set(cand[i].tolist())
    # and it prunes: far fewer candidates than all pairs
    assert sum(len(c) for c in cand) < n * (n - 1) / 2 or n < 10


def test_latest_message_replaces_older() -> None:
    ex = PlanExchange(2, np.array([[0, 1], [1, 0]]))
    assert ex.latest(1) is None
    ex.post([Message(1, 0, np.zeros((3, 5)))])
    ex.post([Message(1, 1, np.ones((3, 5)))])
    msg = ex.latest(1)
    assert msg is not None and msg.stamp == 1
    assert ex.neighbours(0).tolist() == [1]


def test_shift_plan_into_writes_positions_only_and_matches_shift_plan() -> None:
    plan = np.arange(30.0).reshape(6, 5) ** 1.5
    for how in ("hold", "linear"):
        for steps in (0, 1, 4, 9):
            out3 = np.full((6, 3), np.nan)
            assert shift_plan_into(out3, plan, steps, how) is out3
            np.testing.assert_array_equal(out3, shift_plan(plan, steps, how)[:, :3])
    # linear continuation: the last increment repeated past the end
    np.testing.assert_allclose(
        shift_plan(plan, 2, "linear")[-1], plan[-1] + 2 * (plan[-1] - plan[-2])
    )
    with pytest.raises(ValueError, match="y_plan"):
        shift_plan_into(np.empty((5, 5)), plan, 1)
    with pytest.raises(ValueError, match="steps"):
        shift_plan_into(np.empty((6, 5)), plan, -1)


def test_all_pairs_and_k_d_tree_searches_give_the_same_candidates(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The compiled all-pairs search (small fleets) and the k-d tree (large fleets) apply
    the same sphere test, so they find the same candidates; vehicles without a plan have
    none and are nobody's."""
    rng = np.random.default_rng(7)
    n, horizon = 40, 20
    plans = np.zeros((n, horizon, 5))
    plans[:, :, :3] = rng.uniform(0, 40, (n, 1, 3)) + np.cumsum(
        rng.uniform(-0.5, 0.5, (n, horizon, 3)), axis=1
    )
    ex = PlanExchange(n, np.zeros((n, n)))
    ex.post([Message(i, 0, plans[i]) for i in range(n) if i != 5])
    small = [set(c.tolist()) for c in ex.proximity_candidates(6.0)]
    monkeypatch.setattr(network, "_BRUTE_FORCE_FLEET", 0)
    large = [set(c.tolist()) for c in ex.proximity_candidates(6.0)]
    assert small == large
    assert small[5] == set() and all(5 not in c for c in small)
    assert sum(len(c) for c in small) > 0


def test_plans_that_cross_at_different_times_are_not_candidates_without_faults() -> None:
    """Two vehicles cross the same point 10 samples apart: their bounding spheres overlap
    but they are never within the radius at a common sample, so collision avoidance (26)
    has nothing to compare. With link faults (receivers may hold older plans) or plans
    of different periods only the conservative sphere test applies."""
    horizon = 20
    s = np.arange(horizon, dtype=float)
    a = np.zeros((horizon, 5))
    b = np.zeros((horizon, 5))
    a[:, 0] = s - 5.0  # passes x = 0 at sample 5
    b[:, 1] = s - 15.0  # passes y = 0 at sample 15, along y
    ex = PlanExchange(2, np.zeros((2, 2)))
    ex.post([Message(0, 0, a), Message(1, 0, b)])
    assert [c.tolist() for c in ex.proximity_candidates(6.0)] == [[], []]
    close = b.copy()
    close[:, 1] = s - 5.0  # now both at the origin at sample 5
    ex.post([Message(0, 1, a), Message(1, 1, close)])
    assert [c.tolist() for c in ex.proximity_candidates(6.0)] == [[1], [0]]
    ex.post([Message(0, 2, a)])
    ex.post([Message(1, 3, b)])  # different periods: spheres only
    assert [c.tolist() for c in ex.proximity_candidates(6.0)] == [[1], [0]]
    faulty = PlanExchange(2, np.zeros((2, 2)), LinkFaults(delay_periods=1))
    faulty.post([Message(0, 0, a), Message(1, 0, b)])
    faulty.post([Message(0, 1, a), Message(1, 1, b)])
    assert [c.tolist() for c in faulty.proximity_candidates(6.0)] == [[1], [0]]


@pytest.mark.parametrize("all_pairs", [True, False], ids=["all-pairs", "k-d-tree"])
def test_a_plan_with_a_non_finite_position_is_nobodys_candidate(
    all_pairs: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    if not all_pairs:
        monkeypatch.setattr(network, "_BRUTE_FORCE_FLEET", 0)
    plans = np.zeros((3, 20, 5))
    plans[1, :, 0] = 1.0
    plans[2, :, 0] = 2.0
    plans[2, 7, 1] = np.nan
    ex = PlanExchange(3, np.zeros((3, 3)))
    ex.post([Message(i, 0, plans[i]) for i in range(3)])
    assert [c.tolist() for c in ex.proximity_candidates(6.0)] == [[1], [0], []]
