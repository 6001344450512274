"""The closed loop of Figure 2 on short runs: bounds, determinism, incomplete runs, files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import auvdmpc
from auvdmpc.cli import main
from auvdmpc.config import parse_scenario
from auvdmpc.experiments.runner import simulate, write_run
from auvdmpc.metrics.run import position_errors
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import run_closed_loop
from auvdmpc.sim.stop import StopReason

TWO_AUV = """
name: two
duration: 20.0
formation: {kind: line, n_auv: 2, spacing: 8.0}
topology: {adjacency: [[0, 1], [1, 0]], hears_leader: [true, true]}
initial: {kind: explicit, eta: [[28.0, -4.0, -2.0, 0.05, 1.2], [31.0, 5.0, -4.0, -0.05, 2.0]]}
"""

REQUIRED = ("eta", "nu", "tau", "tau_d", "tau_d_hat", "eta_ref", "eta_des", "qp_time", "slack")


@pytest.fixture(scope="module")
def two_auv():
    return parse_scenario(TWO_AUV)


@pytest.mark.parametrize("scheme", ["a", "b", "c"])
def test_short_run_holds_every_bound(two_auv, scheme: str) -> None:
    run = simulate(two_auv, scheme=scheme)
    ds = run.dataset
    assert run.complete, run.metrics["reason"]
    for name in REQUIRED:
        assert name in ds
    assert set(ds["eta"].dims) == {"time", "auv", "dof"}
    s = two_auv
    tau = ds["tau"].values
    lo, hi = np.array(s.inner.tau_min), np.array(s.inner.tau_max)
    tol = 1e-6 * (hi - lo)
    assert np.all(tau >= lo - tol) and np.all(tau <= hi + tol)
    # increments of tau between periods respect (38)
    per_period = tau[:: round(s.controller_period / (s.plant_step * s.output.log_every))]
    dtau = np.diff(per_period, axis=0)
    assert np.all(np.abs(dtau) <= np.array(s.inner.du_max) * (1 + 1e-6))
    if scheme != "c":
        v = ds["v_cmd"].values
        assert np.all(np.abs(v) <= np.array(s.outer.u_max) * (1 + 1e-6))
    assert run.metrics["max_tau_violation"] == 0.0
    assert run.metrics["qp_fallbacks"] == 0
    # the fleet approaches its formation within 20 s
    err = position_errors(ds)
    assert err[-1].max() < 0.5 * err[0].max()


def test_observer_estimate_tracks_the_true_disturbance(two_auv) -> None:
    """Away from the force jumps, the FTESO's estimate follows the exact tau_d (eq. 4)."""
    ds = simulate(two_auv, scheme="a").dataset
    t = ds["time"].values
    e2 = np.linalg.norm(ds["tau_d_hat"].values - ds["tau_d"].values, axis=-1)
    scale = np.linalg.norm(ds["tau_d"].values, axis=-1)
    # samples 0.4 s after each period start: the jump transients have decayed
    late = (t > 5.0) & (np.isclose(t % 0.5, 0.4, atol=1e-6))
    assert np.median(e2[late] / np.maximum(scale[late], 1.0)) < 0.05


def test_same_seed_same_result_and_other_seed_differs() -> None:
    base = auvdmpc.builtin_scenario("paper")
    a = simulate(base, duration=5.0)
    b = simulate(base, duration=5.0)
    c = simulate(base, duration=5.0, seed=1)
    np.testing.assert_array_equal(a.dataset["eta"].values, b.dataset["eta"].values)
    np.testing.assert_array_equal(a.dataset["tau"].values, b.dataset["tau"].values)
    assert not np.array_equal(a.dataset["eta"].values[0], c.dataset["eta"].values[0])


def _run_with_tampered_plant(scenario, at_call: int, tamper):
    """Run ``scenario`` with ``tamper(out_eta, out_nu)`` applied after plant call ``at_call``."""
    setup = build_setup(scenario)
    advance = setup.plant.advance
    calls = {"n": 0}

    def tampered(eta, nu, tau, t0, n_steps, current, out_eta, out_nu, out_tau_d, out_tau_c):
        advance(eta, nu, tau, t0, n_steps, current, out_eta, out_nu, out_tau_d, out_tau_c)
        calls["n"] += 1
        if calls["n"] == at_call:
            tamper(out_eta, out_nu)

    setup.plant.advance = tampered
    return run_closed_loop(setup)


def test_state_blow_up_stops_the_run_and_keeps_what_it_has(two_auv) -> None:
    def blow_up(out_eta, out_nu) -> None:
        out_nu[-1, 1, 0] = np.nan

    logs = _run_with_tampered_plant(two_auv, 4, blow_up)
    assert not logs.complete
    assert "AUV 2" in logs.reason and "NaN" in logs.reason
    assert logs.stop is StopReason.NOT_FINITE and logs.stop.diverged
    assert not logs.stop.interrupted
    assert logs.periods_done == 4
    assert logs.samples_done == 4 * 5
    assert np.isfinite(logs.arrays["eta"][: logs.samples_done]).all()


def test_interruption_is_recorded(two_auv) -> None:
    polls = {"n": 0}

    def stop() -> bool:
        polls["n"] += 1
        return polls["n"] > 3

    run = simulate(two_auv, should_stop=stop)
    assert not run.complete
    assert run.metrics["reason"] == "interrupted"
    assert run.stop_reason is StopReason.STOP_REQUESTED and run.stop_reason.interrupted
    assert run.metrics["duration_s"] == pytest.approx(1.5)


def test_pitch_beyond_the_model_range_stops_the_run(two_auv) -> None:
    """|theta| >= 80 deg (J of eq. 3 near-singular) ends the run with its own reason."""

    def pitch(out_eta, out_nu) -> None:
        out_eta[-1, 0, 3] = np.deg2rad(81.0)

    logs = _run_with_tampered_plant(two_auv, 3, pitch)
    assert (logs.complete, logs.stop, logs.periods_done) == (False, StopReason.PITCH_LIMIT, 3)
    assert "AUV 1 pitched to 81.0 deg" in logs.reason


def test_a_complete_run_says_so(two_auv) -> None:
    run = simulate(two_auv, duration=1.0)
    assert run.complete and run.stop_reason is StopReason.COMPLETED
    assert run.metrics["reason"] == ""


def test_written_run_round_trips(tmp_path: Path, two_auv) -> None:
    run = simulate(two_auv, duration=3.0)
    write_run(run, tmp_path / "r")
    ds, metrics = auvdmpc.load_result(tmp_path / "r")
    np.testing.assert_array_equal(ds["eta"].values, run.dataset["eta"].values)
    assert metrics["scheme"] == "a"
    assert ds.attrs["auvdmpc_version"] == auvdmpc.__version__
    assert parse_scenario(ds.attrs["scenario"]) == parse_scenario(run.dataset.attrs["scenario"])


def test_cli_run_writes_results(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scen = tmp_path / "two.yaml"
    scen.write_text(TWO_AUV)
    out = tmp_path / "out"
    code = main(
        ["run", str(scen), "--scheme", "b", "--duration", "2", "--out", str(out), "--quiet"]
    )
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scheme"] == "b" and metrics["n_auv"] == 2
    assert (out / "result.nc").stat().st_size > 0
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "result.nc"]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["run", "nonexistent.yaml"], "nonexistent.yaml"),
        (["run", "paper", "--scheme", "d"], "--scheme"),
        (["run", "paper", "--duration", "-3"], "--duration"),
        (["run", "paper", "--seed", "x"], "--seed"),
    ],
)
def test_cli_run_bad_input_exits_2(argv: list[str], needle: str, tmp_path: Path, capsys) -> None:
    code = main([*argv, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_cli_run_with_a_missing_solver_exits_2(tmp_path: Path, capsys) -> None:
    """A backend that is not installed is an input error, not a run of fallbacks."""
    scen = tmp_path / "s.yaml"
    scen.write_text('name: x\nduration: 1.0\nsolver: {backend: "qpsolvers:nonexistent"}\n')
    code = main(["run", str(scen), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "solver.backend" in err and "nonexistent" in err
    assert not (tmp_path / "o").exists()


def test_launch_plan_holds_the_pose_at_rest_and_integrates_a_launch_velocity() -> None:
    """The launch pose every vehicle knows (stamp -1): held at rest, bit for bit; with a
    launch surge of 1 m/s at theta = psi = 0 it advances V Ts per sample along x, and a
    yaw rate turns it by r Ts per sample (outer model (19))."""
    from auvdmpc.sim.closed_loop import launch_plan

    eta = np.array([1.0, 2.0, -3.0, 0.0, 0.0])
    np.testing.assert_array_equal(launch_plan(eta, np.zeros(5), 0.5, 4), np.tile(eta, (4, 1)))
    plan = launch_plan(eta, np.array([1.0, 0.0, 0.0, 0.0, 0.0]), 0.5, 4)
    np.testing.assert_allclose(plan[:, 0], 1.0 + 0.5 * np.arange(4), atol=1e-12)
    np.testing.assert_allclose(plan[:, 1:], np.tile(eta[1:], (4, 1)), atol=1e-12)
    turning = launch_plan(eta, np.array([0.0, 0.0, 0.0, 0.0, 0.2]), 0.5, 4)
    np.testing.assert_allclose(turning[:, 4], 0.1 * np.arange(4), atol=1e-12)
