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


def test_bursts_of_lost_plans_still_break_r_s_with_a1_to_a4_held(tmp_path: Path) -> None:
    """The known counterexample of docs/safety.md, pinned: the assumptions hold and r_s
    does not (both vehicles' rows infeasible at once). When a rule makes this draw keep
    r_s, this test fails and the docs' statement must change with it."""
    faults = {"faults.comm.loss_probability": 0.5, "faults.comm.burst_length": 10}
    d, m = _run(tmp_path, "b", {"seed": BURST_SEED, "duration": 10.0, **faults})
    assert m["commitment_breaks"] == 0 and m["tube_exceedances"] == 0  # A1, A4 held
    assert m["qp_fallbacks"] == 0
    assert 1.5 < d < 3.0, f"bursts of losses: pair at {d:.3f} m"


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
    re-anchoring (braking too: it is applied only when it keeps it, docs/safety.md), from
    the second plan on, read from the plans the agents broadcast."""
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
            assert action != SafetyAction.UNCOMMITTED
            moved = new[:-1] - old[1:] - (eta - old[0])
            assert np.all(np.abs(moved) <= slope * lead + 1e-6)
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
