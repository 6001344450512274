"""Injected faults (docs/faults.md): network, sensors, actuators, QPs, NaN,
Ctrl-C. Each fault is checked against what it must do by definition (loss fractions and
burst lengths against their renewal-process values, delays against the message stamps,
clipped forces against the degraded bounds, ...), and every example under
``examples/faults/`` runs."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from auvdmpc.cli import main
from auvdmpc.config import load_scenario, parse_scenario
from auvdmpc.experiments.runner import simulate
from auvdmpc.metrics.run import pair_distances
from auvdmpc.mpc.safety import START_STAMP
from auvdmpc.network import LEADER, NEVER, LinkFaults, Message, PlanExchange, shift_plan
from auvdmpc.sim.build import Seeds, sensors
from auvdmpc.sim.faults import Actuators, Degradation, first_period_at
from auvdmpc.sim.plant import Plant
from auvdmpc.sim.stop import StopReason

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples" / "faults"

TWO_AUV = """
name: two
duration: 20.0
formation: {kind: line, n_auv: 2, spacing: 8.0}
topology: {adjacency: [[0, 1], [1, 0]], hears_leader: [true, true]}
initial: {kind: explicit, eta: [[28.0, -4.0, -2.0, 0.05, 1.2], [31.0, 5.0, -4.0, -0.05, 2.0]]}
observer: {compare: []}
"""

THREE_AUV = """
name: three
duration: 30.0
formation: {kind: line, n_auv: 3, spacing: 8.0}
initial:
  kind: explicit
  eta: [[28, -4, -2, 0.05, 1.2], [31, 5, -4, -0.05, 2.0], [20, 10, -3, 0, 1.5]]
observer: {compare: []}
"""


def _with_faults(base: str, faults: str) -> str:
    return base + "faults:\n" + textwrap.indent(textwrap.dedent(faults).strip(), "  ") + "\n"


def _assert_bounds(run_ds: xr.Dataset, scenario_text: str) -> None:
    """tau within (39) and v_cmd within (24) at every logged sample (docs/decisions.md 'Bounds')."""
    s = parse_scenario(scenario_text)
    tau = run_ds["tau"].values
    lo, hi = np.array(s.inner.tau_min), np.array(s.inner.tau_max)
    tol = 1e-6 * (hi - lo)
    assert np.all(tau >= lo - tol) and np.all(tau <= hi + tol)
    v = run_ds["v_cmd"].values
    finite = np.isfinite(v)
    u_max = np.broadcast_to(np.array(s.outer.u_max), v.shape)
    assert np.all(np.abs(v[finite]) <= u_max[finite] * (1 + 1e-6))


# -- network ---------------------------------------------------------------------------------
def _plan(stamp: int, horizon: int = 4) -> np.ndarray:
    return np.full((horizon, 5), float(stamp))


def _receive_sequence(faults: LinkFaults, periods: int) -> np.ndarray:
    """Stamps AUV 0 holds from AUV 1 at the start of every period (-2: nothing yet)."""
    ex = PlanExchange(2, np.array([[0, 1], [1, 0]]), faults)
    held = np.full(periods, -2)
    for k in range(periods):
        msg = ex.received(0, 1)
        held[k] = -2 if msg is None else msg.stamp
        ex.post([Message(0, k, _plan(k)), Message(1, k, _plan(k))])
    return held


def test_fault_free_exchange_hands_every_receiver_the_newest_plan() -> None:
    ex = PlanExchange(3, np.ones((3, 3)) - np.eye(3))
    ex.post_leader(Message(LEADER, 0, _plan(0)))
    ex.post([Message(j, 0, _plan(j)) for j in range(3)])
    for i in range(3):
        assert ex.received(i, LEADER).stamp == 0  # type: ignore[union-attr]
        for j in range(3):
            assert ex.received(i, j) is ex.latest(j)
    assert ex.messages_lost == 0


def test_independent_losses_have_the_configured_fraction_and_no_memory() -> None:
    p, periods = 0.3, 20_000
    held = _receive_sequence(LinkFaults(loss_probability=p, seed=3), periods)
    # message k (posted in period k) arrived iff AUV 0 holds stamp k in period k + 1
    arrived = held[1:] == np.arange(periods - 1)
    lost = ~arrived
    sigma = math.sqrt(p * (1 - p) / lost.size)
    assert abs(lost.mean() - p) < 4 * sigma
    # independence: P(lost | previous lost) = p
    after_loss = lost[1:][lost[:-1]]
    assert abs(after_loss.mean() - p) < 4 * math.sqrt(p * (1 - p) / after_loss.size)


def test_bursts_have_the_configured_length_and_loss_fraction() -> None:
    p, burst, periods = 0.3, 6, 30_000
    held = _receive_sequence(LinkFaults(loss_probability=p, burst_length=burst, seed=5), periods)
    lost = held[1:] != np.arange(periods - 1)
    edges = np.diff(np.concatenate([[0], lost.astype(int), [0]]))
    lengths = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    # a burst is exactly `burst` messages unless another starts right after it
    assert np.all(lengths % burst == 0)
    # renewal cycle: `burst` lost, then Geometric(q) - 1 received with mean burst (1 - p) / p
    cycles = lengths.size
    assert abs(lost.mean() - p) < 6 * math.sqrt(p * (1 - p) * burst / lost.size) + 2 / cycles


def test_delay_shifts_every_arrival_by_whole_periods() -> None:
    d = 3
    held = _receive_sequence(LinkFaults(delay_periods=d, seed=0), 30)
    assert np.all(held[: d + 1] == -2)
    np.testing.assert_array_equal(held[d + 1 :], np.arange(30 - d - 1))
    ex = PlanExchange(1, np.zeros((1, 1)), LinkFaults(delay_periods=d))
    for k in range(10):
        ex.post_leader(Message(LEADER, k, _plan(k)))
        msg = ex.received(0, LEADER)
        assert (msg is None) if k < d else (msg is not None and msg.stamp == k - d)


def test_launch_poses_reach_every_receiver_whatever_the_link() -> None:
    """The launch poses (stamp START_STAMP) are loaded before the dive: collision
    avoidance reads them (``proximity_plan``) at every receiver from period 0 on a link
    that loses everything, delays by 4 periods or is down from the start, and the
    proximity search sees them; the mailboxes (the formation's neighbour plans) get
    them over the link as before, and the first real plan still obeys the link
    (docs/safety.md "Launch poses")."""
    down = np.full((3, 4), 0)
    for faults in (
        LinkFaults(loss_probability=1.0, seed=1),
        LinkFaults(delay_periods=4, seed=0),
        LinkFaults(down_from=down),
    ):
        ex = PlanExchange(3, np.ones((3, 3)) - np.eye(3), faults, launch_known=True)
        ex.post([Message(j, START_STAMP, _plan(j)) for j in range(3)])
        for i in range(3):
            for j in set(range(3)) - {i}:
                assert ex.received(i, j) is None  # the link lost or delays it
                held = ex.proximity_plan(i, j)
                assert held is not None and held.stamp == START_STAMP
                np.testing.assert_array_equal(held.y_plan, _plan(j))
        assert [len(c) for c in ex.proximity_candidates(100.0)] == [2, 2, 2]
        ex.post([Message(j, 0, _plan(10 + j)) for j in range(3)])
        assert ex.proximity_plan(0, 1).stamp == START_STAMP  # type: ignore[union-attr]
    # without launch_known (not the robust rows) collision avoidance reads the link only,
    # although the search (who is within range) finds the senders
    ex = PlanExchange(3, np.ones((3, 3)) - np.eye(3), LinkFaults(loss_probability=1.0, seed=1))
    ex.post([Message(j, START_STAMP, _plan(j)) for j in range(3)])
    assert ex.proximity_plan(0, 1) is None


def test_link_down_stops_only_that_link() -> None:
    down = np.full((3, 4), NEVER)
    down[0, 1] = 10  # AUV 1 (index 0) stops hearing AUV 2 from period 10
    ex = PlanExchange(3, np.ones((3, 3)) - np.eye(3), LinkFaults(down_from=down))
    for k in range(20):
        ex.post([Message(j, k, _plan(k)) for j in range(3)])
    assert ex.received(0, 1).stamp == 8  # type: ignore[union-attr]  # stamp 9 is due at 10
    assert ex.received(0, 2).stamp == 19  # type: ignore[union-attr]
    assert ex.received(2, 1).stamp == 19  # type: ignore[union-attr]
    assert ex.messages_lost == 11


def test_linear_extrapolation_continues_a_constant_velocity_plan_exactly() -> None:
    velocity = np.array([0.5, -0.2, 0.1, 0.0, 0.01])
    plan = np.arange(1, 9)[:, None] * velocity  # samples 1..8 of a straight run
    for steps in (1, 3, 8, 12):
        expected = np.arange(1 + steps, 9 + steps)[:, None] * velocity
        np.testing.assert_allclose(shift_plan(plan, steps, "linear"), expected, atol=1e-12)
        held = shift_plan(plan, steps, "hold")
        np.testing.assert_array_equal(held[-1], plan[-1])
    one = plan[:1]
    np.testing.assert_array_equal(shift_plan(one, 2, "linear"), one)
    with pytest.raises(ValueError, match="extrapolation"):
        shift_plan(plan, 1, "cubic")  # type: ignore[arg-type]


# -- closed loop: communication ---------------------------------------------------------------
def test_message_loss_is_survived_and_logged() -> None:
    text = _with_faults(THREE_AUV, "comm: {loss_probability: 0.3}")
    run = simulate(parse_scenario(text))
    ds = run.dataset
    assert run.complete
    lost, delivered = ds.attrs["messages_lost"], ds.attrs["messages_delivered"]
    n = lost + delivered
    assert abs(lost / n - 0.3) < 4 * math.sqrt(0.3 * 0.7 / n)
    assert ds["stale_neighbours"].values.sum() > 0
    assert ds["plan_age"].values.max() > 1 and ds["leader_age"].values.max() > 0
    _assert_bounds(ds, text)
    assert run.metrics["min_pair_distance_m"] >= 3.0


def test_delayed_plans_are_used_with_their_age() -> None:
    d = 4
    text = _with_faults(TWO_AUV, f"comm: {{delay_periods: {d}}}")
    ds = simulate(parse_scenario(text)).dataset
    leader_age = ds["leader_age"].values
    plan_age = ds["plan_age"].values
    assert np.all(leader_age[:d] == -1)  # nothing has arrived yet: own-plan fallback
    assert np.all(leader_age[d:] == d)
    assert np.all(plan_age[d + 1 :] == d + 1)
    assert np.all(ds["stale_neighbours"].values[d + 1 :] == 1)
    _assert_bounds(ds, text)


def test_leader_link_down_ages_the_plan_then_drops_it() -> None:
    text = _with_faults(THREE_AUV, "comm: {link_down: [{from: 0, to: 3, at: 5.0}]}")
    s = parse_scenario(text)
    run = simulate(s)
    age = run.dataset["leader_age"].values[:, 2]
    k0 = first_period_at(5.0, s.controller_period)
    assert np.all(age[:k0] == 0)
    horizon = s.outer.Np
    np.testing.assert_array_equal(age[k0 : k0 + horizon], np.arange(1, horizon + 1))
    assert np.all(age[k0 + horizon :] == -1)  # older than its length: dropped
    assert np.all(run.dataset["leader_age"].values[:, :2] == 0)
    assert run.complete


# -- sensors ---------------------------------------------------------------------------------
def test_sensor_noise_of_both_sections_adds_in_quadrature() -> None:
    text = """
    name: noisy
    disturbance: {sensor_noise: {position_sigma: 0.3, velocity_sigma: 0.05}}
    faults: {sensing: {position_sigma: 0.4, velocity_sigma: 0.12}}
    """
    s = parse_scenario(textwrap.dedent(text))
    model = sensors(s, Seeds.from_seed(s.seed))
    assert model is not None
    eta = np.tile([10.0, 20.0, -5.0, 0.1, 1.0], (4, 1))
    nu = np.tile([0.5, 0.0, 0.1, 0.0, 0.02], (4, 1))
    draws = np.array([np.concatenate(model.measure(k, eta, nu), axis=1) for k in range(3000)])
    err = draws - np.concatenate([eta, nu], axis=1)[None]
    n = err.shape[0] * err.shape[1]
    pos_std = err[..., :3].std()
    vel_std = err[..., 5:].std()
    assert abs(pos_std - 0.5) < 5 * 0.5 / math.sqrt(2 * 3 * n)
    assert abs(vel_std - 0.13) < 5 * 0.13 / math.sqrt(2 * 5 * n)
    np.testing.assert_array_equal(err[..., 3:5], 0.0)


def test_position_dropout_holds_the_last_fix() -> None:
    text = """
    name: dropout
    faults: {sensing: {dropout: {start: 2.0, end: 4.0, auv: 2}}}
    """
    s = parse_scenario(textwrap.dedent(text))
    model = sensors(s, Seeds.from_seed(s.seed))
    assert model is not None
    nu = np.zeros((4, 5))
    for k in range(12):
        eta = np.tile([float(k), 0.0, -1.0, 0.0, 0.5], (4, 1))
        measured, _ = model.measure(k, eta, nu)
        in_dropout = 4 <= k < 8
        expected_x = 3.0 if in_dropout else float(k)
        assert measured[1, 0] == expected_x
        assert np.all(measured[[0, 2, 3], 0] == k)
        assert model.fix_age[1] == (k - 3 if in_dropout else 0)


def test_dead_reckoning_follows_a_constant_velocity_exactly() -> None:
    """For constant body velocity and attitude, eq. (3) integrates exactly by Euler."""
    from auvdmpc.sim.faults import Sensors
    from auvdmpc.vehicle.model import kinematics_matrix

    Ts = 0.5
    model = Sensors(2, dropout=(3, 9), dead_reckoning=True, controller_period=Ts)
    nu = np.tile([0.6, -0.1, 0.05, 0.0, 0.0], (2, 1))
    start = np.array([[5.0, -2.0, -3.0, 0.1, 0.7], [0.0, 9.0, -1.0, -0.05, 2.0]])
    rate = np.array([kinematics_matrix(e)[:3, :3] @ v[:3] for e, v in zip(start, nu, strict=True)])
    for k in range(12):
        truth = start.copy()
        truth[:, :3] += k * Ts * rate
        measured, _ = model.measure(k, truth, nu)
        np.testing.assert_allclose(measured, truth, rtol=0, atol=1e-12)
        assert np.all(model.fix_age == (k - 2 if 3 <= k < 9 else 0))


def test_dropout_run_recovers_and_logs_the_fix_age() -> None:
    text = _with_faults(TWO_AUV, "sensing: {dropout: {start: 8.0, end: 12.0}}")
    s = parse_scenario(text)
    run = simulate(s)
    age = run.dataset["position_fix_age"].values
    k0, k1 = first_period_at(8.0, 0.5), first_period_at(12.0, 0.5)
    np.testing.assert_array_equal(age[k0:k1, 0], np.arange(1, k1 - k0 + 1))
    assert np.all(age[:k0] == 0) and np.all(age[k1:] == 0)
    assert run.complete
    _assert_bounds(run.dataset, text)


# -- actuators -------------------------------------------------------------------------------
def test_actuators_clip_to_the_degraded_bounds_and_zero_a_stopped_vehicle() -> None:
    lo, hi = np.array([-200, -500, -500, -7, -10.0]), np.array([300, 500, 500, 7, 10.0])
    act = Actuators(lo, hi, 2, [Degradation(0, 4, 0.25, 3, False)], [(1, 5)])
    cmd = np.array([[250.0, 0, 0, 0, 9.0], [-150.0, 0, 0, 3.0, -9.0]])
    for k in range(7):
        act.begin_period(k)
        out = act.apply(k, cmd)
        assert out[0, 4] == (2.5 if k >= 3 else 9.0)
        np.testing.assert_array_equal(out[1], 0.0 if k >= 5 else cmd[1])
    np.testing.assert_array_equal(cmd[0], [250.0, 0, 0, 0, 9.0])  # input not mutated


@pytest.mark.parametrize("told", [True, False])
def test_degraded_thruster_told_or_not(told: bool) -> None:
    fraction, at = 0.1, 5.0
    text = _with_faults(
        TWO_AUV,
        f"actuation: {{degrade: [{{auv: 1, dof: 0, fraction: {fraction}, at: {at},"
        f" controller_told: {str(told).lower()}}}]}}",
    )
    s = parse_scenario(text)
    ds = simulate(s).dataset
    after = ds["time"].values >= at
    x_lo, x_hi = fraction * s.inner.tau_min[0], fraction * s.inner.tau_max[0]
    applied = ds["tau"].values[after, 0, 0]
    commanded = ds["tau_cmd"].values[after, 0, 0]
    assert np.all(applied <= x_hi + 1e-9) and np.all(applied >= x_lo - 1e-9)
    assert applied.max() == pytest.approx(x_hi)  # the helix needs more than 30 N
    np.testing.assert_array_equal(ds["tau_cmd"].values[~after], ds["tau"].values[~after])
    np.testing.assert_array_equal(ds["tau_cmd"].values[:, 1], ds["tau"].values[:, 1])
    if told:
        np.testing.assert_allclose(commanded, applied, rtol=0, atol=1e-9)
    else:
        assert commanded.max() > 2 * x_hi  # the controller still asks for more
        assert commanded.max() <= s.inner.tau_max[0] + 1e-9
    _assert_bounds(ds, text)


STOP_AHEAD = """
name: stop-ahead
duration: 40.0
reference: {kind: line, line: {start: [0.0, 0.0, -5.0], velocity: [0.5, 0.0, 0.0]}}
formation: {kind: explicit, n_auv: 2, offsets: [[0.0, 0.0, 0.0], [8.0, 0.0, 0.0]]}
topology: {adjacency: [[0, 1], [1, 0]], hears_leader: [true, true]}
initial: {kind: explicit, eta: [[0.0, 0.0, -5.0, 0.0, 0.0], [8.0, 0.0, -5.0, 0.0, 0.0]]}
observer: {compare: []}
faults: {actuation: {stop: [{auv: 2, at: 2.0}]}}
"""


def test_others_keep_clear_of_a_stopped_vehicle() -> None:
    """AUV 2 stops in AUV 1's lane; AUV 1's slot then runs through it."""
    s = parse_scenario(STOP_AHEAD)
    run = simulate(s)
    ds = run.dataset
    k0 = first_period_at(2.0, s.controller_period)
    after = ds["time"].values >= 2.0
    np.testing.assert_array_equal(ds["tau"].values[after, 1], 0.0)
    assert np.all(ds["qp_status"].values[k0:, 1] == -1)
    assert ds["n_ca_constraints"].values[k0:, 0].max() > 0
    dist, _ = pair_distances(ds)
    assert dist.min() >= s.outer.collision.r_s - 0.05
    # the same run without collision avoidance passes through the stopped vehicle
    blind, _ = pair_distances(simulate(s, collision=False).dataset)
    assert blind.min() < s.outer.collision.r_s - 1.0


# -- numerical -------------------------------------------------------------------------------
def test_forced_qp_failures_fall_back_and_are_counted() -> None:
    failures = [(1, 5), (1, 6), (2, 10)]
    entries = ", ".join(f"{{auv: {a}, period: {k}}}" for a, k in failures)
    text = _with_faults(TWO_AUV, f"numerical: {{fail_qp_at: [{entries}]}}")
    run = simulate(parse_scenario(text))
    status = run.dataset["qp_status"].values
    expected = np.ones_like(status)
    for auv, k in failures:
        expected[k, auv - 1, :] = 0
    np.testing.assert_array_equal(status, expected)
    assert run.metrics["qp_fallbacks"] == 2 * len(failures)
    assert run.dataset.attrs["qp_failures_injected"] == 2 * len(failures)
    assert run.complete
    _assert_bounds(run.dataset, text)


def _run_with_poisoned_plant(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    poison: Callable[[np.ndarray, np.ndarray], None],
) -> tuple[str, dict[str, object], Path]:
    """``auvdmpc run`` of TWO_AUV whose 7th plant call (t = 3.0-3.5 s) is passed to
    ``poison(out_eta, out_nu)`` after integrating; returns stderr, metrics, output folder."""
    original = Plant.advance
    calls = {"n": 0}

    def poisoned(self: Plant, eta: np.ndarray, *args: object) -> None:
        original(self, eta, *args)  # type: ignore[arg-type]
        calls["n"] += 1
        if calls["n"] == 7:
            poison(args[-4], args[-3])  # type: ignore[arg-type]

    monkeypatch.setattr(Plant, "advance", poisoned)
    scenario = tmp_path / "two.yaml"
    scenario.write_text(TWO_AUV)
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out), "--quiet"]) == 3
    err = capsys.readouterr().err
    return err, json.loads((out / "metrics.json").read_text()), out


def test_nan_state_stops_the_run_writes_it_and_exits_nonzero(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def end_of_period(out_eta: np.ndarray, out_nu: np.ndarray) -> None:
        out_eta[-1, 1, 2] = np.nan

    err, metrics, out = _run_with_poisoned_plant(tmp_path, monkeypatch, capsys, end_of_period)
    assert "state of AUV 2 became NaN at t = 3.50 s" in err and err.count("\n") == 1
    assert metrics["complete"] is False and "NaN" in str(metrics["reason"])
    with xr.open_dataset(out / "result.nc", engine="h5netcdf") as ds:
        assert ds.attrs["complete"] == 0
        assert ds.sizes["period"] == 7
        assert np.isfinite(ds["eta"].values).all()


def test_state_that_turns_nan_inside_a_period_stops_the_run_at_that_step(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The observers see the plant-rate states before the period ends: a NaN there is a
    stopped run naming the step (not an observer's ValueError)."""

    def inside_period(out_eta: np.ndarray, out_nu: np.ndarray) -> None:
        out_nu[10:, 1, 0] = np.nan

    err, metrics, _ = _run_with_poisoned_plant(tmp_path, monkeypatch, capsys, inside_period)
    assert "state of AUV 2 became NaN at t = 3.11 s" in err and err.count("\n") == 1
    assert metrics["complete"] is False and "NaN" in str(metrics["reason"])


def test_state_leaving_the_model_range_stops_the_run(tmp_path: Path) -> None:
    out = tmp_path / "range"
    status = main(["run", str(EXAMPLES / "model_range.yaml"), "--out", str(out), "--quiet"])
    assert status == 3
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["complete"] is False and "|theta| >= 80 deg" in metrics["reason"]


# -- examples ---------------------------------------------------------------------------------
def _example_names() -> list[str]:
    return sorted(p.name for p in EXAMPLES.glob("*.yaml"))


def test_there_is_an_example_for_every_fault() -> None:
    kinds = set()
    for name in _example_names():
        faults = load_scenario(EXAMPLES / name).faults
        comm, sensing, act = faults.comm, faults.sensing, faults.actuation
        kinds |= {
            k
            for k, on in (
                ("loss", comm.loss_probability > 0 and comm.burst_length == 1),
                ("burst", comm.burst_length > 1),
                ("delay", comm.delay_periods > 0),
                ("link_down", bool(comm.link_down)),
                ("noise", sensing.position_sigma > 0 and sensing.velocity_sigma > 0),
                ("dropout", sensing.dropout is not None),
                ("told", any(d.controller_told for d in act.degrade)),
                ("untold", any(not d.controller_told for d in act.degrade)),
                ("stop", bool(act.stop)),
                ("qp", bool(faults.numerical.fail_qp_at)),
            )
            if on
        }
    assert kinds == {
        "loss", "burst", "delay", "link_down", "noise", "dropout", "told", "untold", "stop", "qp"
    }  # fmt: skip
    assert "model_range.yaml" in _example_names()


@pytest.mark.parametrize("name", _example_names())
def test_every_fault_example_runs(name: str) -> None:
    run = simulate(load_scenario(EXAMPLES / name), duration=60.0)
    if name == "model_range.yaml":
        assert not run.complete and "pitched" in run.metrics["reason"]
        return
    assert run.complete, run.metrics["reason"]
    assert run.metrics["max_tau_violation"] == 0.0
    assert run.metrics["max_velocity_violation"] == 0.0


# -- Ctrl-C ----------------------------------------------------------------------------------
_SIGNAL_WHEN_RUNNING = """
import sys
import auvdmpc.experiments.runner as runner
from auvdmpc.cli import main

original = runner.simulate

def simulate(*args, progress=None, **kwargs):
    def report(done, total):
        if done == 20:
            print("running", flush=True)
        if progress is not None:
            progress(done, total)
    return original(*args, progress=report, **kwargs)

runner.simulate = simulate
sys.exit(main(sys.argv[1:]))
"""


def _default_sigint() -> None:
    """``preexec_fn`` of the children Ctrl-C is sent to: SIGINT at its default, as a terminal
    gives it, whatever this suite inherited (a shell starts background jobs with SIGINT
    ignored, and children inherit that; Python then installs no handler)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_during_run_writes_the_partial_result(tmp_path: Path) -> None:
    scenario = tmp_path / "long.yaml"
    scenario.write_text(TWO_AUV.replace("duration: 20.0", "duration: 3600.0"))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-c", _SIGNAL_WHEN_RUNNING, "run", str(scenario), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    assert proc.stdout is not None
    assert proc.stdout.readline() == "running\n"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "Traceback" not in err and "interrupted (Ctrl-C)" in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["complete"] is False
    with xr.open_dataset(out / "result.nc", engine="h5netcdf") as ds:
        assert ds.attrs["reason"] == "interrupted (Ctrl-C)"
        assert 20 <= ds.sizes["period"] < 7200
        assert np.isfinite(ds["eta"].values).all()
    assert not list(out.glob(".*.tmp"))


def test_ctrl_c_swallowed_by_a_callback_still_stops_the_run() -> None:
    """numba's compiler runs callbacks in which Python drops a KeyboardInterrupt (a kernel
    compiled for the first time mid-run, in a fresh clone): the run still stops, at the
    next period, as Ctrl-C (docs/decisions.md "Ctrl-C")."""
    periods = []

    def progress(done: int, total: int) -> None:
        periods.append(done)
        if done == 5:
            try:  # what the callback does to the KeyboardInterrupt of the handler
                os.kill(os.getpid(), signal.SIGINT)
                for _ in range(1000):  # the handler runs between bytecodes
                    pass
            except KeyboardInterrupt:
                pass

    # Python's handler, as a terminal's session has it (not SIG_IGN, see _default_sigint)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        run = simulate(parse_scenario(TWO_AUV), progress=progress)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert run.stop_reason is StopReason.CTRL_C
    assert run.dataset.attrs["reason"] == "interrupted (Ctrl-C)"
    assert periods[-1] == 5 and run.dataset.sizes["period"] == 5


def test_ctrl_c_during_reproduce_keeps_finished_runs(tmp_path: Path) -> None:
    out = tmp_path / "repro"
    proc = subprocess.Popen(
        [sys.executable, "-m", "auvdmpc.cli", "reproduce", "--quick", "--quiet", "--workers",
         "1", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # a terminal's Ctrl-C reaches the whole process group
        preexec_fn=_default_sigint,
    )  # fmt: skip
    runs = out / "runs"
    try:
        for _ in range(4800):  # up to 4 min: a cold numba cache compiles first
            if runs.exists() and any((d / "metrics.json").exists() for d in runs.iterdir()):
                break
            try:
                proc.wait(timeout=0.05)
            except subprocess.TimeoutExpired:
                continue
            pytest.fail(f"reproduce ended before a run finished: {proc.stderr.read()}")  # type: ignore[union-attr]
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    # (workers hit inside numba's compiler may print ignored-exception notes before it)
    assert err.endswith("error: interrupted\n")
    finished = [d for d in runs.iterdir() if (d / "metrics.json").exists()]
    assert finished
    for d in finished:
        metrics = json.loads((d / "metrics.json").read_text())
        assert not metrics["reason"].startswith("interrupted")
        with xr.open_dataset(d / "result.nc", engine="h5netcdf") as ds:
            assert ds.attrs["requested_duration"] == 40.0
    assert not list(out.rglob(".*.tmp"))
    assert not (out / "report.html").exists()
