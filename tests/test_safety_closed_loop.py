"""The safety layer in closed loop, judged by the distances in result.nc (docs/safety.md).

A few of the hardest cases, short: a fresh random start whose pairs come within 2.86 m
with the nominal (midpoint) rows, and plans 8 periods late (4 s) on the paper scenario,
where they came within 1.74 m (a) and 1.45 m (b). The pair distances
are read from the written result.nc (``eta``), not from a metric of the code under test.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from auvdmpc.config import builtin_scenario, load_scenario, with_overrides
from auvdmpc.experiments.runner import simulate, write_run
from auvdmpc.log_codes import QpStatus
from auvdmpc.mpc.safety import SafetyAction

#: A fresh start from the Section 4 ranges (draw 19 of examples/sweeps/safety_fresh_starts.yaml)
#: whose pairs came within 2.86 m (schemes a and b) with the midpoint rows.
HARD_SEED = 8569207864994186


def _min_distance(path: Path) -> float:
    """Smallest distance between any two vehicles over every logged sample of result.nc."""
    with xr.open_dataset(path / "result.nc") as ds:
        pos = ds["eta"].values[..., :3]
    n = pos.shape[1]
    i, j = np.triu_indices(n, k=1)
    return float(np.linalg.norm(pos[:, i] - pos[:, j], axis=-1).min())


def _run(tmp_path: Path, scheme: str, overrides: dict[str, object]) -> tuple[float, dict]:
    scenario = with_overrides(
        builtin_scenario("paper"), {"outer.collision.form": "robust", **overrides}
    )
    run = simulate(scenario, scheme=scheme)
    out = write_run(run, tmp_path / scheme)
    return _min_distance(out), run.metrics


@pytest.mark.parametrize("scheme", ["a", "b", "c"])
def test_hard_fresh_start_keeps_r_s(tmp_path: Path, scheme: str) -> None:
    d, m = _run(tmp_path, scheme, {"seed": HARD_SEED, "duration": 30.0})
    assert d >= 3.0, f"scheme {scheme}: pair at {d:.3f} m"
    assert m["max_tau_violation"] <= 1e-6
    if scheme != "c":  # scheme (c)'s velocity bound is soft (docs/decisions.md "Bounds")
        assert m["max_velocity_violation"] <= 1e-6


def _velocity_excess(path: Path, scenario_fields: dict[str, object]) -> float:
    """Largest excess of the realised nu (u, v, w, q, r) in result.nc over the bounds (24)."""
    outer = with_overrides(builtin_scenario("paper"), scenario_fields).outer
    with xr.open_dataset(path / "result.nc") as ds:
        nu = ds["nu"].values
    lo, hi = np.array(outer.u_min), np.array(outer.u_max)
    return float(np.max(np.maximum(nu - hi, lo - nu)))


#: No velocity tube for scheme (c): its rows on the predicted nu at the paper's bounds.
NO_VELOCITY_TUBE = {
    "outer.collision.velocity_tube": 0.0,
    "outer.collision.velocity_tube_growth": 0.0,
    "outer.collision.velocity_tube_max": 0.0,
    "outer.collision.rate_tube": 0.0,
}


@pytest.mark.parametrize(("tube", "kept"), [(NO_VELOCITY_TUBE, False), ({}, True)])
def test_scheme_c_velocity_tube_keeps_the_realised_velocity_bound(
    tmp_path: Path, tube: dict[str, float], kept: bool
) -> None:
    """Scheme (c) bounds its predicted velocities, which miss the realised ones by up to
    0.19 m/s a period, more a few leads on: without a tube the realised nu exceeded (24)
    by 0.20 m/s here; with the default tube, growing with the lead, not at all (nu from
    result.nc). Not a guarantee: over fresh draws a few runs still exceed (24) by a few
    cm/s (docs/safety.md "Scheme (c)")."""
    fields = {"seed": HARD_SEED, "duration": 30.0, **tube}
    _run(tmp_path, "c", fields)
    excess = _velocity_excess(tmp_path / "c", fields)
    assert (excess <= 1e-9) is kept and (kept or excess > 0.1), f"excess {excess:.4f} m/s"


#: Fresh starts of examples/sweeps/safety_fresh_starts.yaml, scheme (c). Draws 1292 and 192:
#: velocity rows farther ahead that could not hold relaxed the first lead's through their
#: one shared slack, the realised nu went 0.138 and 0.136 m/s over (24) within 5 s. Draws
#: 1516 and 1430, with that fixed and the tube growing by 0.1 a lead: a period's error left
#: the first lead's rows infeasible the period after, 0.049 and 0.031 m/s over (24).
FAR_ROWS_SEEDS = (4012986218840477, 62056099843116, 5327147088242531, 957384938842518)


@pytest.mark.parametrize("seed", FAR_ROWS_SEEDS)
def test_scheme_c_first_lead_keeps_the_realised_velocity_bound(tmp_path: Path, seed: int) -> None:
    """With a slack of their own the first lead's velocity rows hold whenever they can;
    with the tube growing by at least its first share a lead they stay feasible from period
    to period, and that share covers one period's prediction error: nu (from result.nc)
    keeps (24) (docs/safety.md "Scheme (c)")."""
    fields = {"seed": seed, "duration": 10.0}
    _run(tmp_path, "c", fields)
    excess = _velocity_excess(tmp_path / "c", fields)
    assert excess <= 1e-9, f"excess {excess:.4f} m/s"


#: Fresh starts of examples/sweeps/safety_fresh_starts.yaml, scheme (c) (draws 616, 1011,
#: 1328, 1678): DAQP stopped on the single loop's QP at the solver tolerance 1e-9
#: (cycling, or exit flag 4) in their first 10 s and the loop fell back to the previous
#: plan's forces, unchecked; over 120 s their nu went up to 1.9 mm/s over (24).
STOPPED_QP_SEEDS = (1172216118506989, 5218799419958240, 1805365637222336, 7254839048743262)


@pytest.mark.parametrize("seed", STOPPED_QP_SEEDS)
def test_scheme_c_answers_a_stopped_qp_and_keeps_the_velocity_bound(
    tmp_path: Path, seed: int
) -> None:
    """A QP on which DAQP stops is solved again at DAQP's own tolerance (docs/decisions.md
    "QP solver"): no fallback, and nu (from result.nc) keeps (24)."""
    fields = {"seed": seed, "duration": 10.0}
    _run(tmp_path, "c", fields)
    excess = _velocity_excess(tmp_path / "c", fields)
    with xr.open_dataset(tmp_path / "c" / "result.nc") as ds:
        status = ds["qp_status"].values
    assert not (status == QpStatus.FALLBACK).any(), "a QP fell back"
    assert excess <= 1e-9, f"excess {excess:.4f} m/s"


@pytest.mark.parametrize("scheme", ["a", "b"])
def test_delayed_plans_keep_r_s(tmp_path: Path, scheme: str) -> None:
    # the paper scenario's seed: with the midpoint rows a pair comes within 1.74 m (a)
    # and 1.45 m (b) here
    d, _ = _run(tmp_path, scheme, {"duration": 30.0, "faults.comm.delay_periods": 8})
    assert d >= 3.0, f"scheme {scheme}, delay 8 periods: pair at {d:.3f} m"


#: Draw 58 of examples/sweeps/safety_loss.yaml (half the messages lost in bursts of 10):
#: both vehicles of a pair have infeasible rows at once in the start-up (docs/safety.md
#: "What is guaranteed"), scheme (b) comes to 1.92 m at t = 5.9 s.
BURST_SEED = 6334424952580551


def test_bursts_of_lost_plans_keep_r_s(tmp_path: Path) -> None:
    """A counterexample of an earlier revision (docs/safety.md "Launch poses"): a burst
    lost AUV 1's launch pose and every plan of its first 5 s at AUV 4, which then kept no
    row against it and the pair came to 1.92 m. With the launch poses known to all, the
    pair keeps r_s (distances from result.nc) and A1 holds."""
    faults = {"faults.comm.loss_probability": 0.5, "faults.comm.burst_length": 10}
    d, m = _run(tmp_path, "b", {"seed": BURST_SEED, "duration": 10.0, **faults})
    assert m["tube_exceedances"] == 0 and m["qp_fallbacks"] == 0  # A1 held
    assert d >= 3.0, f"bursts of losses: pair at {d:.3f} m"


#: A draw of the independent-loss sweep (examples/sweeps/safety_loss.yaml, 50 % lost, draw
#: 14 of scheme (b)) where both vehicles of a pair are infeasible at once.
BOTH_INFEASIBLE_SEED = 5579157372453379


def test_vehicles_infeasible_at_once_brake_out_of_their_boxes(tmp_path: Path) -> None:
    """AUVs 1 and 4 (plans 1-6 periods old) both have infeasible rows from t = 7.5 s on,
    closing at 3 m/s. Keeping their commitment boxes (the rule of the revision before)
    they came to 2.78 m at t = 11.3 s with A1 and A4 held; braking out of the box when it
    is safer (docs/safety.md "When the rows cannot hold") keeps r_s, and the breach of A4
    is logged in result.nc (distances and actions read from it)."""
    faults = {"faults.comm.loss_probability": 0.5, "faults.comm.burst_length": 1}
    scenario = with_overrides(
        builtin_scenario("paper"), {"seed": BOTH_INFEASIBLE_SEED, "duration": 14.0, **faults}
    )
    run = simulate(scenario, scheme="b")
    out = write_run(run, tmp_path / "b")
    assert run.metrics["tube_exceedances"] == 0 and run.metrics["qp_fallbacks"] == 0
    with xr.open_dataset(out / "result.nc") as ds:
        pair = ds["eta"].values[:, [0, 3], :3]
        actions = ds["safety_backup"].values[:, [0, 3]]
    distance = np.linalg.norm(pair[:, 0] - pair[:, 1], axis=1)
    assert distance.min() >= 3.0, f"pair at {distance.min():.3f} m"
    assert (actions == SafetyAction.BRAKE_UNCOMMITTED).any()
    # the metric counts every vehicle's breaches of A4, the pair's among them
    pair_breaks = np.isin(actions, [SafetyAction.UNCOMMITTED, SafetyAction.BRAKE_UNCOMMITTED])
    assert run.metrics["commitment_breaks"] >= int(pair_breaks.sum()) >= 1


def test_launch_poses_and_first_plans_get_the_reachable_radius(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Nobody commits to a launch pose (stamp -1) or to a first plan (stamp 0): the rows
    against them use the reachable radius (``cold``), later plans the committed one. With
    every plan delayed by 2 periods, period k holds launch poses (age k + 1) up to k = 2,
    first plans at k = 3 and committed plans of age 3 from k = 4."""
    from auvdmpc.agent import Agent
    from auvdmpc.mpc.safety import SafetyLayer
    from auvdmpc.sim.build import build_setup
    from auvdmpc.sim.closed_loop import run_closed_loop

    period: list[int] = []
    seen: list[tuple[int, np.ndarray, np.ndarray | None]] = []
    step, radii_into = Agent.step, SafetyLayer.radii_into

    def step_spy(self, k, *args, **kwargs):  # type: ignore[no-untyped-def]
        period.append(k)
        return step(self, k, *args, **kwargs)

    def radii_spy(self, out, ages, position_bounds, cold=None):  # type: ignore[no-untyped-def]
        seen.append((period[-1], ages.copy(), None if cold is None else cold.copy()))
        return radii_into(self, out, ages, position_bounds, cold)

    monkeypatch.setattr(Agent, "step", step_spy)
    monkeypatch.setattr(SafetyLayer, "radii_into", radii_spy)
    scenario = with_overrides(
        builtin_scenario("paper"),
        {"seed": HARD_SEED, "duration": 4.0, "faults.comm.delay_periods": 2},
    )
    run_closed_loop(build_setup(scenario, scheme="a"))
    assert {k for k, _, _ in seen} >= {0, 1, 2, 3, 4, 5}
    for k, ages, cold in seen:
        np.testing.assert_array_equal(ages, min(k + 1, 3))
        expected_cold = k <= 3
        assert (cold is not None and bool(cold.all())) == expected_cold, (k, cold)
        assert expected_cold or cold is None or not cold.any()


@pytest.mark.parametrize(
    "overrides",
    [{"seed": HARD_SEED}, {"faults.comm.delay_periods": 8}],
    ids=["fresh-start", "delay-8"],
)
def test_midpoint_form_breaks_r_s_here(tmp_path: Path, overrides: dict[str, object]) -> None:
    """The cases are hard: the nominal rows of the midpoint form do not keep r_s on them
    (so the tests above can fail)."""
    fields = {"duration": 30.0, "outer.collision.form": "midpoint", **overrides}
    d, _ = _run(tmp_path, "a", fields)
    assert d < 3.0


def test_consecutive_plans_keep_the_commitment() -> None:
    """A4 in closed loop: every broadcast plan keeps its lead-l sample within
    (delta + heading_anchor V Ts) l per axis of the previous broadcast plan translated by the
    re-anchoring, from the second plan on, read from the plans the agents broadcast, except
    the periods logged as breaches of A4 (UNCOMMITTED, BRAKE_UNCOMMITTED), which do leave
    the box: the log is honest both ways."""
    from auvdmpc.sim.build import build_setup
    from auvdmpc.sim.closed_loop import run_closed_loop

    scenario = with_overrides(
        builtin_scenario("paper"),
        {"seed": HARD_SEED, "duration": 20.0, "outer.collision.form": "robust"},
    )
    setup = build_setup(scenario, scheme="b")
    plans: list[list[tuple[np.ndarray, np.ndarray, int]]] = [[] for _ in setup.agents]
    for i, agent in enumerate(setup.agents):
        original = agent.step

        def step(k, eta, *args, _orig=original, _i=i, **kwargs):  # type: ignore[no-untyped-def]
            out = _orig(k, eta, *args, **kwargs)
            plans[_i].append(
                (np.array(eta[:3]), out.message.y_plan[:, :3].copy(), out.safety_action)
            )
            return out

        agent.step = step  # type: ignore[method-assign]
    run_closed_loop(setup)
    outer = setup.agents[0].outer
    assert outer is not None and outer.safety is not None
    model = outer.safety.model
    slope = model.params.commitment + model.params.heading_anchor * model.chord
    lead = np.arange(1, setup.horizon)[:, None]
    checked = 0
    for per_auv in plans:
        # the first plan is cold: nothing commits to it (docs/safety.md "Cold start")
        for (_, old, _), (eta, new, action) in itertools.pairwise(per_auv[1:]):
            excess = np.abs(new[:-1] - old[1:] - (eta - old[0])) - slope * lead
            if action in (SafetyAction.UNCOMMITTED, SafetyAction.BRAKE_UNCOMMITTED):
                assert excess.max() > -1e-6
            else:
                assert excess.max() <= 1e-6
            checked += 1
    assert checked > 100


def test_crowded_fleet_keeps_r_s(tmp_path: Path) -> None:
    """64 vehicles of examples/grid16_lemniscate.yaml (scenario seed 1), the first 10 s:
    while a fallback declared the previous plan translated but flew its moves (its next
    QP, against that plan, failed again, so AUV 7 flew on at 1.8 m/s for 13 periods with
    a tube error up to 0.82 m), a pair came within 2.12 m at 9.1 s (docs/decisions.md
    "Safety: fallbacks, braking and the commitment"). Distances and tube errors are read
    from result.nc."""
    scenario = with_overrides(
        load_scenario(Path(__file__).parents[1] / "examples" / "grid16_lemniscate.yaml"),
        {"formation.n_auv": 64, "seed": 1, "duration": 10.0, "outer.collision.form": "robust"},
    )
    out = write_run(simulate(scenario, scheme="a"), tmp_path / "grid64")
    assert _min_distance(out) >= 3.0
    with xr.open_dataset(out / "result.nc") as ds:
        tube = ds["tube_error"].values
        anchor = float(ds.attrs["safety_anchor"])
    assert np.nanmax(tube) <= anchor  # A1 held: every declared plan was flown


#: A fresh draw of benchmarks/unseen_cases.py: 16 vehicles, half the messages lost in bursts
#: of 10 (docs/safety.md "When the rows cannot hold").
GRID_BURST_SEED = 876061536002765


def test_dense_grid_under_bursts_of_loss_keeps_r_s(tmp_path: Path) -> None:
    """Plans 6-21 periods old, every vehicle's rows infeasible against the stalest, widest
    spheres. With one slack for all rows the QP paid for those and its rows against the
    fresh neighbours cost nothing: AUVs 9 and 12 closed at 1.2 m/s to 2.31 m at t = 30.6
    s. A slack per neighbour keeps every row that can hold; distances from result.nc."""
    scenario = with_overrides(
        load_scenario(Path(__file__).parents[1] / "examples" / "grid16_lemniscate.yaml"),
        {
            "seed": GRID_BURST_SEED,
            "duration": 32.0,
            "outer.collision.form": "robust",
            "faults.comm.loss_probability": 0.5,
            "faults.comm.burst_length": 10,
        },
    )
    run = simulate(scenario, scheme="a")
    out = write_run(run, tmp_path / "grid16")
    assert run.metrics["tube_exceedances"] == 0  # A1 held
    assert _min_distance(out) >= 3.0
    with xr.open_dataset(out / "result.nc") as ds:
        slack = ds["slack"].values
    assert np.nanmax(slack) > 10.0  # the regime: rows far from holding


def test_left_out_plans_change_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    """Proximity plans left out as too far for any row (Agent._others_near, plans_apart)
    leave every logged array of a robust run as it is without the test, and the test
    does leave plans out on the paper scenario (it is not vacuous)."""
    from auvdmpc.agent import Agent
    from auvdmpc.mpc.safety import plans_apart

    scenario = with_overrides(builtin_scenario("paper"), {"duration": 60.0})
    calls = {"apart": 0, "tested": 0}

    def counted(own: np.ndarray, other: np.ndarray, reach: float) -> bool:
        calls["tested"] += 1
        apart = bool(plans_apart(own, other, reach))
        calls["apart"] += apart
        return apart

    monkeypatch.setattr("auvdmpc.agent.plans_apart", counted)
    pruned = simulate(scenario, scheme="a").dataset
    monkeypatch.setattr(Agent, "_prunes_against", lambda self, commitments: None)
    full = simulate(scenario, scheme="a").dataset
    assert calls["apart"] > 100 and calls["tested"] > calls["apart"]
    for name in full.data_vars:
        if name in ("qp_time", "controller_time"):  # wall clock
            continue
        a, b = pruned[name].values, full[name].values
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), name
