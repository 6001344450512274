"""The broadcast commitment (docs/safety.md "Broadcast commitment") against independent
references: the funnel's widths by hand, the hard rows against the box they encode, the
receivers' bound against chains of plans built to keep the box, the capped radii against
the radius formula, the TDMA stamps against the channel's own slots, and a closed loop
over an 80 bit/s link whose distances are read from result.nc."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import auvdmpc
from auvdmpc.comm.channel import AcousticChannel, AcousticSettings
from auvdmpc.config import ScenarioError, scenario_from_mapping
from auvdmpc.mpc.broadcast import (
    BROADCAST_FIRST_LEAD,
    Broadcast,
    broadcast_breach,
    broadcast_rho,
    broadcast_rows,
    broadcast_widths,
)
from auvdmpc.mpc.safety import (
    MAX_TABULATED_AGE,
    SafetyLayer,
    SafetyParameters,
    UncertaintyModel,
    capped_radii,
    motion_bounds,
)
from auvdmpc.mpc.settings import PAPER_DU_V_MAX, PAPER_DU_V_MIN, PAPER_U_V_MAX, PAPER_U_V_MIN
from auvdmpc.network import shift_plan

NP = 20
BOUNDS = motion_bounds(0.5, PAPER_DU_V_MIN, PAPER_DU_V_MAX, PAPER_U_V_MIN, PAPER_U_V_MAX, 0.5)
PARAMS = SafetyParameters(
    r_s=3.0, tube=0.35, anchor=0.35, heading_anchor=0.04, commitment=0.0, guarantee_leads=1
)
MODEL = UncertaintyModel(BOUNDS, PARAMS, NP)


def test_widths_are_a_funnel() -> None:
    W = broadcast_widths(0.5, 0.1, NP)
    assert W[0] == W[1] == 0.5  # leads 1, 2
    assert W[2] == pytest.approx(0.6) and W[-1] == pytest.approx(0.5 + 0.1 * 18)
    # computed once and shared by every caller: read-only, so none can change another's
    assert broadcast_widths(0.5, 0.1, NP) is W
    with pytest.raises(ValueError, match="read-only"):
        W[0] = 1.0


def test_rows_encode_the_box() -> None:
    rng = np.random.default_rng(3)
    n_z = 7
    gamma = rng.normal(size=(NP, 5, n_z))
    free = rng.normal(size=(NP, 5))
    ref = rng.normal(size=(NP, 3)) * 3
    c = Broadcast(ref, 0.4, 0.05)
    C, lo, hi = broadcast_rows(gamma, free, c)
    assert C.shape == (3 * (NP - BROADCAST_FIRST_LEAD + 1), n_z)
    W = broadcast_widths(0.4, 0.05, NP)
    for _ in range(200):
        z = rng.normal(size=n_z) * 0.3
        plan = free[:, :3] + np.einsum("lcz,z->lc", gamma[:, :3], z)
        inside = bool(np.all(np.abs(plan[1:] - ref[1:]) <= W[1:, None]))
        rows_hold = bool(np.all((C @ z >= lo) & (C @ z <= hi)))
        assert inside == rows_hold
        excess = float(np.max(np.abs(plan[1:] - ref[1:]) - W[1:, None]))
        assert broadcast_breach(np.hstack([plan, np.zeros((NP, 2))]), c) == pytest.approx(
            max(excess, 0.0), abs=1e-12
        )
    # lead 1 is free: a plan off at its first sample only keeps the box
    plan = ref.copy()
    plan[0] += 10.0
    assert broadcast_breach(plan, c) == 0.0


def _kept(rng: np.random.Generator, reference: np.ndarray, W: np.ndarray) -> np.ndarray:
    """A plan at the extremes of the box around ``reference`` (leads 2..Np), lead 1 free."""
    plan = reference + rng.choice([-1.0, 1.0], size=reference.shape) * W[:, None]
    plan[0] = reference[0] + rng.normal(size=3)
    return plan


@pytest.mark.parametrize("missed", [0, 1, 2])
def test_receivers_bound_holds_for_chains_that_keep_the_box(missed: int) -> None:
    """B_0 held at stamp 0; the sender broadcast B_1..B_missed (stamps 3, 6, ...) that the
    receiver does not hold; its current plan at k = 8 keeps the box of the newest. The
    distance of its plan at leads 1..G+1 from B_0 shifted by the same rule (linear past
    its end) is within rho_B minus the one-period term at lead 1 (tested separately)."""
    rng = np.random.default_rng(missed)
    delta, growth = 0.5, 0.1
    W = broadcast_widths(delta, growth, NP)
    k = 8
    stamps = [0] + [3 * (n + 1) for n in range(missed)]
    worst = 0.0
    for _ in range(300):
        base = np.cumsum(rng.normal(scale=0.4, size=(NP, 3)), axis=0)
        plans = [base]
        for a, b in itertools.pairwise(stamps):
            plans.append(_kept(rng, shift_plan(plans[-1], b - a, "linear"), W))
        current = _kept(rng, shift_plan(plans[-1], k - stamps[-1], "linear"), W)
        held = shift_plan(plans[0], k - stamps[0], "linear")
        gap = np.linalg.norm(current[1] - held[1])  # lead 2 (G = 1)
        worst = max(worst, gap)
        links = tuple(k - s for s in stamps[1:])
        bound = broadcast_rho(MODEL, math.sqrt(3) * delta, links, delta, growth)
        assert gap <= bound - MODEL.plan_radius(1, 1) + 1e-9
    # the bound is not loose: chains at the corners of the boxes come close to it
    assert worst > 0.8 * (bound - MODEL.plan_radius(1, 1))


def test_links_past_their_end_widen_at_the_relative_speed() -> None:
    base = broadcast_rho(MODEL, 1.0, (), 0.5, 0.1)
    inside = broadcast_rho(MODEL, 1.0, (NP - 2,), 0.5, 0.1)  # lead G+1 = Np: last sample
    past = broadcast_rho(MODEL, 1.0, (NP + 1,), 0.5, 0.1)  # 3 samples past its end
    W_end = 0.5 + 0.1 * (NP - 2)
    assert inside - base == pytest.approx(math.sqrt(3) * W_end)
    assert past - inside == pytest.approx(3 * 2 * BOUNDS.speed * BOUNDS.Ts)
    # an event trigger's current plan may be new: one period of the age model at lead 2
    trig = broadcast_rho(MODEL, 0.3, (), 0.0, 0.0, in_box=False)
    assert trig == pytest.approx(0.3 + MODEL.plan_radius(1, 2))


def test_capped_radii_take_the_smaller_bound() -> None:
    layer = SafetyLayer(MODEL, 1.0, 1e-3)
    ages = np.array([1, 9, 40], dtype=np.int64)
    bounds = np.array([0.0, 0.05, 0.1])
    plain = layer.radii_into(np.empty((3, NP)), ages, bounds)
    assert np.array_equal(capped_radii(layer, ages, bounds, np.full(3, np.inf)), plain)
    caps = np.array([10.0, 2.0, 2.0])
    got = capped_radii(layer, ages, bounds, caps)
    chord = BOUNDS.speed * BOUNDS.Ts
    expected = math.sqrt((3.0 + 0.7 + 2.0) ** 2 + chord**2)
    assert got[0] == pytest.approx(plain[0])  # the age model is the tighter one
    assert got[1] == pytest.approx(np.full(NP, expected))
    assert got[2] == pytest.approx(np.full(NP, expected))
    assert (got <= plain + 1e-12).all()


def test_capped_radii_without_a_cap_are_the_layers_radii_bit_for_bit() -> None:
    # first plans (the reachable radius) and ages past the table (widened per period)
    layer = SafetyLayer(MODEL, 1.0, 1e-3)
    ages = np.array([0, 1, 7, MAX_TABULATED_AGE, MAX_TABULATED_AGE + 13], dtype=np.int64)
    bounds = np.array([0.0, 0.3, 0.05, 0.1, 2.0])
    cold = np.array([True, False, True, False, True])
    plain = layer.radii_into(np.empty((5, NP)), ages, bounds, cold)
    assert np.array_equal(capped_radii(layer, ages, bounds, np.full(5, np.inf), cold), plain)


def test_slot_stamps_match_the_channel_schedule() -> None:
    ch = AcousticChannel(4, AcousticSettings(bit_rate=80.0))
    Ts = 0.5
    for node in range(4):
        expected = [
            p - 1
            for p in range(3, 200)
            for _, n in ch.slots(p * Ts, (p + 1) * Ts)
            if n == node and 2 <= p - 1 <= 190
        ]
        assert ch.slot_stamps(node, 2, 190, Ts) == expected
    aloha = AcousticChannel(4, AcousticSettings(mac="aloha"))  # type: ignore[arg-type]
    assert aloha.slot_stamps(0, 0, 10, Ts) is None


def test_commitment_needs_the_robust_form_without_a4() -> None:
    comm = {"channel": "acoustic", "commitment": 0.5}
    with pytest.raises(ScenarioError, match=r"comm\.commitment"):
        scenario_from_mapping({"name": "x", "comm": comm})
    with pytest.raises(ScenarioError, match=r"comm\.commitment"):
        scenario_from_mapping(
            {"name": "x", "comm": comm, "outer": {"collision": {"form": "robust"}}}
        )


@pytest.mark.parametrize(
    ("comm", "named"),
    [
        ({"channel": "ideal", "commitment": 0.5}, "ideal channel"),
        ({"channel": "acoustic", "commitment": 0.5, "acoustic": {"mac": "aloha"}}, "'aloha'"),
    ],
)
def test_commitment_needs_a_slot_schedule(comm: dict[str, object], named: str) -> None:
    # without TDMA slots the commitment would be silently unused: refused, naming why
    robust = {"collision": {"form": "robust", "commitment": 0.0}}
    with pytest.raises(ScenarioError, match=rf"comm\.commitment.*{named}.*TDMA"):
        scenario_from_mapping({"name": "x", "comm": comm, "outer": robust})
    tdma = {"channel": "acoustic", "commitment": 0.5}
    assert scenario_from_mapping({"name": "x", "comm": tdma, "outer": robust}).comm.commitment


def test_closed_loop_at_80_bps_keeps_r_s_and_the_box() -> None:
    scenario = scenario_from_mapping(
        {
            "name": "x",
            "duration": 40.0,
            "outer": {"collision": {"form": "robust", "commitment": 0.0}},
            "comm": {"channel": "acoustic", "commitment": 0.5, "acoustic": {"bit_rate": 80.0}},
        }
    )
    run = auvdmpc.simulate(scenario, seed=3)
    ds = run.dataset
    pos = ds["eta"].values[..., :3]  # distances from the logged poses, not a metric
    n = pos.shape[1]
    closest = min(
        float(np.linalg.norm(pos[:, i] - pos[:, j], axis=1).min())
        for i in range(n)
        for j in range(i + 1, n)
    )
    assert closest >= ds.attrs["r_s"]
    breach = ds["broadcast_breach"].values
    assert np.isfinite(breach).any()  # the box was kept from the first broadcast on
    assert ds["plan_age"].values.max() > NP  # plans older than their horizon were used
    assert run.metrics["broadcast_breaches"] == int((breach[np.isfinite(breach)] > 1e-3).sum())
