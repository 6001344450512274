"""Sweeps: the sweep file, its plan, and its execution on Dask (docs/sweeps.md).

The plan tests check the draws against their distributions (Kolmogorov-Smirnov and
chi-square tests), the paired design and the ids. The execution tests run one small sweep
(2 AUVs, 2 s runs) in this process as the reference and compare every non-timing metric and
the trajectories of the Dask executions with it: on a 2-worker LocalCluster, with a worker
killed mid-sweep, and restarted after an interruption.
"""

from __future__ import annotations

import json
import logging
import math
import os
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from scipy import stats

from auvdmpc import cli
from auvdmpc.config import ScenarioError, builtin_scenario
from auvdmpc.config.sweep import (
    COLLISION_PATH,
    Sweep,
    draw_seed,
    load_sweep,
    parse_sweep,
    sweep_to_yaml,
)
from auvdmpc.experiments.sweep import (
    TIMING_METRICS,
    WORKER_ENV,
    run_status,
    run_sweep,
    run_sweep_serial,
    summary_table,
)
from auvdmpc.sweep_report import group_statistics

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples" / "sweeps"
INVALID = Path(__file__).resolve().parent / "data" / "invalid_sweeps"

#: Every invalid sweep file: the field the error must name (None: the document itself) and
#: a piece of text the message must contain.
INVALID_CASES: dict[str, tuple[str | None, str]] = {
    "base_not_scenario.yaml": ("base", "int 5"),
    "bad_scheme.yaml": ("schemes[1]", "'a', 'b' or 'c'"),
    "collision_not_bool.yaml": ("collision[0]", "valid boolean"),
    "collision_twice.yaml": ("collision", "grid.outer.collision.enabled varies too"),
    "duration_below_period.yaml": ("duration", "controller_period: 0.5 s is longer"),
    "empty.yaml": (None, "the sweep is empty"),
    "empty_grid_values.yaml": ("grid.outer.Nc", "an empty list"),
    "empty_schemes.yaml": ("schemes", "an empty list"),
    "grid_bad_path.yaml": ("grid.outer..Nc", "not a dotted field path"),
    "grid_index_out_of_range.yaml": ("grid.outer.Q_f[7]", "index 7 is out of range"),
    "grid_not_list.yaml": ("grid.outer.Nc", "expected a list of values"),
    "grid_repeated_value.yaml": ("grid.outer.Nc[2]", "listed twice"),
    "grid_value_invalid.yaml": ("grid.outer.Nc", "value 0 gives an invalid scenario"),
    "grid_varies_scheme.yaml": ("grid.scheme", "list the schemes under 'schemes'"),
    "identical_draws.yaml": ("random", "runs 0 and 1 are identical"),
    "invalid_base_file.yaml": ("base.outer.Nc", "30 is larger than Np = 20"),
    "invalid_inline_base.yaml": ("base.outer.Nc", "greater than or equal to 1"),
    "missing_name.yaml": ("name", "required"),
    "negative_duration.yaml": ("duration", "greater than 0"),
    "not_mapping.yaml": (None, "a sweep is a mapping"),
    "overlapping_fields.yaml": ("random.fields.outer.Q_f[0]", "same value as grid.outer.Q_f"),
    "random_count_zero.yaml": ("random.count", "greater than or equal to 1"),
    "random_draw_invalid.yaml": ("random.fields.outer.Nc", "valid integer"),
    "random_integer_floats.yaml": ("random.fields.outer.Nc.integer", "integers"),
    "random_log_uniform_zero.yaml": (
        "random.fields.disturbance.paper_gain.log_uniform",
        "not positive",
    ),
    "random_uniform_reversed.yaml": (
        "random.fields.outer.collision.margin.uniform",
        "low 0.3 is not below high 0.1",
    ),
    "random_unknown_distribution.yaml": (
        "random.fields.outer.collision.margin.gaussian",
        "unknown key 'gaussian'",
    ),
    "repeated_scheme.yaml": ("schemes", "item 2 ('a') repeats"),
    "seed_varied_twice.yaml": ("random.vary_seed", "random.vary_seed: false"),
    "unknown_base.yaml": ("base", "did you mean 'paper'?"),
    "unknown_grid_field.yaml": ("grid.outer.Ncc", "did you mean 'Nc'?"),
    "unknown_key.yaml": ("schemse", "did you mean 'schemes'?"),
}

#: The sweep every execution test runs: 2 grid points x 2 draws x 3 schemes = 12 runs.
SMALL_SWEEP = """
name: small
base:
  name: two-auvs
  formation: {kind: line, n_auv: 2}
schemes: [a, b, c]
duration: 2.0
grid:
  outer.Q_f[0]: [50.0, 100.0]
random:
  count: 2
  seed: 5
  fields:
    outer.collision.margin: {uniform: [0.1, 0.3]}
"""


def _plan(text: str) -> Sweep:
    return parse_sweep(text)


# -- the sweep file and its plan ------------------------------------------------------------
def test_every_invalid_file_is_listed() -> None:
    assert sorted(p.name for p in INVALID.glob("*.yaml")) == sorted(INVALID_CASES)
    assert len(INVALID_CASES) >= 10


@pytest.mark.parametrize("name", sorted(INVALID_CASES))
def test_invalid_sweep_exits_2_naming_the_field(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    field, text = INVALID_CASES[name]
    path = INVALID / name
    with pytest.raises(ScenarioError) as caught:
        load_sweep(path)
    assert caught.value.field == field
    status = cli.main(["sweep", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert text in err
    if field is not None:
        assert f"{field}:" in err or f"unknown key {field!r} at top level" in err
    # validation happens before anything is written
    assert not (tmp_path / "out").exists()


def test_plan_order_and_counts() -> None:
    sweep = _plan(SMALL_SWEEP)
    assert len(sweep.runs) == 2 * 2 * 3
    assert [r.index for r in sweep.runs] == list(range(12))
    # grid point slowest, then draw, then scheme
    assert [(r.grid_point, r.draw, r.scheme) for r in sweep.runs[:4]] == [
        (0, 0, "a"),
        (0, 0, "b"),
        (0, 0, "c"),
        (0, 1, "a"),
    ]
    assert {dict(r.values)["outer.Q_f[0]"] for r in sweep.runs[:6]} == {50.0}
    assert sweep.varied_paths == ("outer.Q_f[0]", "outer.collision.margin")
    for run in sweep.runs:
        scenario = sweep.scenario_for(run)
        assert scenario.scheme == run.scheme
        assert scenario.seed == run.seed
        assert scenario.duration == 2.0
        assert scenario.outer.Q_f[0] == dict(run.values)["outer.Q_f[0]"]
        assert scenario.outer.collision.margin == dict(run.values)["outer.collision.margin"]


def test_draws_are_paired_across_grid_points_and_schemes() -> None:
    sweep = _plan(SMALL_SWEEP)
    by_draw: dict[int | None, set[tuple[int, float]]] = {}
    for run in sweep.runs:
        by_draw.setdefault(run.draw, set()).add(
            (run.seed, dict(run.values)["outer.collision.margin"])
        )
    # one (seed, margin) per draw whatever the grid point and scheme
    assert all(len(v) == 1 for v in by_draw.values())
    assert len({next(iter(v)) for v in by_draw.values()}) == 2
    # the per-draw seed is the documented SeedSequence derivation, within 53 bits
    assert {r.seed for r in sweep.runs if r.draw == 1} == {draw_seed(5, 1)}
    assert all(0 <= r.seed < 2**53 for r in sweep.runs)


def test_ids_are_deterministic_unique_and_survive_a_round_trip() -> None:
    sweep = _plan(SMALL_SWEEP)
    ids = [r.run_id for r in sweep.runs]
    assert len(set(ids)) == len(ids)
    assert ids == [r.run_id for r in _plan(SMALL_SWEEP).runs]
    assert all(
        i.startswith(f"{r.scheme}-") and len(i) == 18 for i, r in zip(ids, sweep.runs, strict=True)
    )
    again = parse_sweep(sweep_to_yaml(sweep))
    assert [r.run_id for r in again.runs] == ids
    assert again.base == sweep.base
    # any change of the base changes every id
    longer = _plan(SMALL_SWEEP.replace("duration: 2.0", "duration: 2.5"))
    assert not set(ids) & {r.run_id for r in longer.runs}


def test_adding_a_field_keeps_the_draws_of_the_others() -> None:
    text = "name: x\nrandom:\n  count: 20\n  seed: 9\n  fields:\n"
    one = _plan(text + "    disturbance.paper_gain: {uniform: [0.0, 2.0]}\n")
    two = _plan(
        text
        + "    outer.collision.margin: {uniform: [0.1, 0.3]}\n"
        + "    disturbance.paper_gain: {uniform: [0.0, 2.0]}\n"
    )
    gains_one = [dict(r.values)["disturbance.paper_gain"] for r in one.runs]
    gains_two = [dict(r.values)["disturbance.paper_gain"] for r in two.runs]
    assert gains_one == gains_two
    other_seed = _plan(
        (text + "    disturbance.paper_gain: {uniform: [0.0, 2.0]}\n").replace(
            "seed: 9", "seed: 10"
        )
    )
    assert [dict(r.values)["disturbance.paper_gain"] for r in other_seed.runs] != gains_one


def test_draws_follow_their_distributions() -> None:
    count = 400
    sweep = _plan(
        f"""
name: distributions
random:
  count: {count}
  seed: 3
  fields:
    disturbance.paper_gain: {{uniform: [0.5, 2.0]}}
    uncertainty.scale: {{log_uniform: [0.1, 1.0]}}
    outer.Nc: {{integer: [3, 6]}}
    outer.collision.form: {{choice: [midpoint, paper]}}
"""
    )
    values = pd.DataFrame([dict(r.values) for r in sweep.runs])
    gain = values["disturbance.paper_gain"].to_numpy()
    assert gain.min() >= 0.5 and gain.max() < 2.0
    assert stats.kstest(gain, stats.uniform(0.5, 1.5).cdf).pvalue > 1e-3
    log_scale = np.log10(values["uncertainty.scale"].to_numpy())
    assert stats.kstest(log_scale, stats.uniform(-1.0, 1.0).cdf).pvalue > 1e-3
    nc = values["outer.Nc"]
    assert all(isinstance(v, int) for v in nc)
    counts = nc.value_counts().reindex([3, 4, 5, 6], fill_value=0).to_numpy()
    assert counts.sum() == count  # both ends included, nothing outside
    assert stats.chisquare(counts).pvalue > 1e-3
    forms = values["outer.collision.form"].value_counts()
    assert set(forms.index) == {"midpoint", "paper"}
    assert stats.binomtest(int(forms["paper"]), count).pvalue > 1e-3


def test_grid_of_fleet_sizes_gets_the_ring_of_each_size() -> None:
    sweep = load_sweep(EXAMPLES / "fleet_size_grid.yaml")
    sizes = {sweep.scenario_for(r).n_auv for r in sweep.runs}
    assert sizes == {2, 4, 6, 8, 12}
    run = next(r for r in sweep.runs if dict(r.values)["formation.n_auv"] == 6)
    adjacency = np.array(sweep.scenario_for(run).topology.adjacency)
    assert adjacency.shape == (6, 6) and (adjacency.sum(axis=1) == 1).all()


def test_examples_load() -> None:
    ic = load_sweep(EXAMPLES / "initial_conditions_1000.yaml")
    assert len(ic.runs) == 3000 and ic.schemes == ("a", "b", "c")
    assert len({r.seed for r in ic.runs}) == 1000  # one initial condition per draw
    paper = builtin_scenario("paper")
    assert ic.base.initial == paper.initial  # the Section 4 ranges
    gains = load_sweep(EXAMPLES / "gain_grid.yaml")
    assert len(gains.runs) == 3 * 3 * 10 * 2
    robustness = load_sweep(EXAMPLES / "robustness.yaml")
    assert {r.collision for r in robustness.runs} == {True, False}
    assert all(
        robustness.scenario_for(r).outer.collision.enabled is r.collision
        for r in robustness.runs[:8]
    )
    assert COLLISION_PATH in robustness.runs[0].overrides()


def test_group_statistics_on_a_known_table() -> None:
    table = pd.DataFrame(
        {
            "scheme": ["a", "a", "a", "a", "b"],
            "grid_point": [0, 0, 0, 0, 0],
            "status": ["ok", "ok", "incomplete", "failed", "ok"],
            "collision_free": [True, False, True, None, True],
            "tau_bound_violated": [False, True, False, None, False],
            "velocity_bound_violated": [False, False, True, None, None],
            "settling_time_s": [10.0, np.nan, 30.0, np.nan, 5.0],
            "rms_formation_error_m": [0.1, 0.3, 0.2, np.nan, 0.05],
            "min_pair_distance_m": [4.0, 2.5, 3.5, np.nan, 6.0],
            "qp_time_mean_s": [1e-4, 2e-4, 3e-4, np.nan, 5e-4],
            "qp_time_p99_s": [2e-4, 4e-4, 9e-4, np.nan, 1e-3],
            "qp_fallbacks": [0, 2, 1, np.nan, 0],
        }
    )
    a, b = group_statistics(table).to_dict("records")
    assert (a["runs"], a["with_results"], a["complete"], a["failed"]) == (4, 3, 2, 1)
    assert a["collision_free"] == 2 and math.isclose(a["collision_free_rate"], 2 / 3)
    assert a["bound_violations"] == 2  # one force, one velocity command
    assert a["never_settled"] == 1 and a["settling_median_s"] == 20.0
    assert a["rms_error_median_m"] == 0.2 and a["rms_error_max_m"] == 0.3
    assert a["min_distance_worst_m"] == 2.5 and a["qp_fallbacks"] == 3
    assert math.isclose(a["qp_time_median_ms"], 0.2) and math.isclose(a["qp_time_p99_max_ms"], 0.9)
    assert b["collision_free_rate"] == 1.0 and b["bound_violations"] == 0


# -- execution --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_sweep() -> Sweep:
    return _plan(SMALL_SWEEP)


@pytest.fixture(scope="module")
def serial_dir(small_sweep: Sweep, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("serial")
    outcome = run_sweep_serial(small_sweep, out)
    assert (outcome.ok, outcome.failed, outcome.executed) == (12, 0, 12)
    return out


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.CRITICAL,
            env=WORKER_ENV,
        ) as cluster,
        distributed.Client(cluster) as dask_client,
    ):
        yield dask_client


def _metrics(out: Path, run_id: str) -> dict[str, Any]:
    raw = json.loads((out / "runs" / run_id / "metrics.json").read_text())
    return {k: v for k, v in raw.items() if k not in TIMING_METRICS}


def _assert_same_runs(sweep: Sweep, out: Path, reference: Path) -> None:
    for run in sweep.runs:
        assert run_status(out / "runs" / run.run_id) == "ok", run.run_id
        assert _metrics(out, run.run_id) == _metrics(reference, run.run_id)
        with (
            xr.open_dataset(out / "runs" / run.run_id / "result.nc", engine="h5netcdf") as got,
            xr.open_dataset(
                reference / "runs" / run.run_id / "result.nc", engine="h5netcdf"
            ) as ref,
        ):
            np.testing.assert_array_equal(got["eta"].values, ref["eta"].values)
            np.testing.assert_array_equal(got["tau"].values, ref["tau"].values)


def test_two_workers_reproduce_the_serial_runs(
    small_sweep: Sweep, serial_dir: Path, client: Any, tmp_path: Path
) -> None:
    seen: list[tuple[int, int]] = []
    outcome = run_sweep(
        small_sweep, tmp_path, client=client, progress=lambda d, t: seen.append((d, t))
    )
    assert (outcome.planned, outcome.executed, outcome.ok, outcome.failed) == (12, 12, 12, 0)
    assert seen[0] == (0, 12) and seen[-1] == (12, 12) and len(seen) == 13
    _assert_same_runs(small_sweep, tmp_path, serial_dir)
    # the summary holds one row per run with every varied value and the files' metrics
    table = pd.read_parquet(tmp_path / "summary.parquet")
    assert list(table["run_id"]) == [r.run_id for r in small_sweep.runs]
    csv = pd.read_csv(tmp_path / "summary.csv")
    assert list(csv["run_id"]) == list(table["run_id"])
    for k, run in enumerate(small_sweep.runs):
        metrics = json.loads((tmp_path / "runs" / run.run_id / "metrics.json").read_text())
        assert table["outer.Q_f[0]"][k] == dict(run.values)["outer.Q_f[0]"]
        assert table["outer.collision.margin"][k] == dict(run.values)["outer.collision.margin"]
        assert table["seed"][k] == run.seed
        for key in ("min_pair_distance_m", "rms_formation_error_m", "qp_solves"):
            assert table[key][k] == metrics[key]
        for name, observer in metrics["observers"].items():
            assert table[f"observers.{name}.rms_e2"][k] == pytest.approx(
                observer["rms_e2"], nan_ok=True
            )
        assert bool(table["collision_free"][k]) == (metrics["min_pair_distance_m"] >= 3.0)
    page = (tmp_path / "summary.html").read_text()
    assert "data:image/png;base64," in page
    assert "http://" not in page and "https://" not in page
    for scheme in ("scheme a", "scheme b", "scheme c"):
        assert scheme in page


def test_a_worker_killed_mid_sweep_loses_nothing(
    small_sweep: Sweep, serial_dir: Path, client: Any, tmp_path: Path
) -> None:
    pids = client.run(os.getpid)
    killed: list[int] = []

    def kill_a_busy_worker(done: int, total: int) -> None:
        if done >= 1 and not killed:
            busy = sorted(w for w, keys in client.processing().items() if keys)
            assert busy, "no run in flight when the worker was to be killed"
            killed.append(pids[busy[0]])
            os.kill(pids[busy[0]], signal.SIGKILL)

    outcome = run_sweep(small_sweep, tmp_path, client=client, progress=kill_a_busy_worker)
    assert killed and killed[0] not in client.run(os.getpid).values()
    assert (outcome.ok, outcome.failed, outcome.missing) == (12, 0, 0)
    _assert_same_runs(small_sweep, tmp_path, serial_dir)
    assert not list((tmp_path / "runs").glob(".*"))  # no half-written folder left


def test_a_restart_skips_finished_runs(
    small_sweep: Sweep, serial_dir: Path, client: Any, tmp_path: Path
) -> None:
    def interrupt(done: int, total: int) -> None:
        if done == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep_serial(small_sweep, tmp_path, progress=interrupt)
    runs = tmp_path / "runs"
    finished = {p.name: (p / "metrics.json").stat() for p in runs.iterdir() if p.is_dir()}
    assert len(finished) == 4
    # what a killed worker leaves behind: a half-written temporary folder
    (runs / ".a-0000000000000000.x.tmp").mkdir()
    (runs / ".a-0000000000000000.x.tmp" / "metrics.json").write_text("{")
    outcome = run_sweep(small_sweep, tmp_path, client=client)
    assert (outcome.skipped, outcome.executed, outcome.ok) == (4, 8, 12)
    for name, before in finished.items():
        after = (runs / name / "metrics.json").stat()
        assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    assert not list(runs.glob(".*"))
    _assert_same_runs(small_sweep, tmp_path, serial_dir)
    table = summary_table(small_sweep, tmp_path)
    assert (table["status"] == "ok").all()


def test_failed_runs_are_recorded_and_do_not_stop_the_others(client: Any, tmp_path: Path) -> None:
    sweep = _plan(
        """
name: with-failures
base: {name: two-auvs, formation: {kind: line, n_auv: 2}}
schemes: [a, b]
duration: 1.0
grid:
  solver.backend: [daqp, "qpsolvers:nonexistent"]
"""
    )
    # through the scheduler's address, as `--scheduler` does
    outcome = run_sweep(sweep, tmp_path, scheduler=client.scheduler.address)
    assert (outcome.ok, outcome.failed) == (2, 2)
    table = pd.read_parquet(tmp_path / "summary.parquet")
    failed = table[table["status"] == "failed"]
    assert set(failed["solver.backend"]) == {"qpsolvers:nonexistent"}
    assert set(failed["error_type"]) == {"SolverUnavailable"}
    assert all("nonexistent" in reason for reason in failed["failure"])
    record = json.loads((tmp_path / "runs" / failed["run_id"].iloc[0] / "failed.json").read_text())
    assert "Traceback" in record["traceback"]
    page = (tmp_path / "summary.html").read_text()
    assert all(run_id in page for run_id in failed["run_id"])
    # a restart keeps the recorded failures; --retry-failed runs them again
    markers = [tmp_path / "runs" / run_id / "marker" for run_id in failed["run_id"]]
    for marker in markers:
        marker.write_text("written before the restart")
    again = run_sweep(sweep, tmp_path, client=client)
    assert (again.skipped, again.executed, again.failed) == (4, 0, 2)
    assert all(marker.exists() for marker in markers)
    retried = run_sweep(sweep, tmp_path, client=client, retry_failed=True)
    assert (retried.skipped, retried.executed, retried.failed) == (2, 2, 2)
    assert not any(marker.exists() for marker in markers)


def test_cli_on_one_local_worker_and_restart(
    small_sweep: Sweep, serial_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep_file = tmp_path / "sweep.yaml"
    sweep_file.write_text(SMALL_SWEEP)
    out = tmp_path / "out"
    # run_sweep's own LocalCluster: one worker process, one thread, WORKER_ENV
    assert cli.main(["sweep", str(sweep_file), "--out", str(out), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "12 runs (0 already done, 12 run now): 12 complete, 0 stopped early, 0 failed" in printed
    _assert_same_runs(small_sweep, out, serial_dir)
    assert (out / "summary.html").is_file() and (out / "summary.csv").is_file()
    assert parse_sweep((out / "sweep.yaml").read_text()).runs == small_sweep.runs
    stamps = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/metrics.json")}
    assert cli.main(["sweep", str(sweep_file), "--out", str(out), "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    status = cli.main(
        ["sweep", str(sweep_file), "--out", str(out), "--workers", "2", "--scheduler", "tcp://x:1"]
    )
    assert status == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_run_sweep_rejects_conflicting_targets(small_sweep: Sweep, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="workers, scheduler: expected at most one"):
        run_sweep(small_sweep, tmp_path, workers=2, scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(ValueError, match="workers: expected an integer >= 1, got 0"):
        run_sweep(small_sweep, tmp_path, workers=0)
    assert not tmp_path.joinpath("runs").exists()


def test_runs_that_keep_killing_workers_are_recorded(
    small_sweep: Sweep, serial_dir: Path, client: Any, tmp_path: Path
) -> None:
    # allowed-failures 0: the first worker death already counts as "keeps killing workers"
    scheduler = client.cluster.scheduler
    allowed = scheduler.allowed_failures
    pids = client.run(os.getpid)
    killed: list[str] = []

    def kill_a_busy_worker(done: int, total: int) -> None:
        if done >= 1 and not killed:
            busy = sorted(w for w, keys in client.processing().items() if keys)
            killed.append(busy[0])
            os.kill(pids[busy[0]], signal.SIGKILL)

    scheduler.allowed_failures = 0
    try:
        outcome = run_sweep(small_sweep, tmp_path, client=client, progress=kill_a_busy_worker)
    finally:
        scheduler.allowed_failures = allowed
    assert outcome.failed >= 1 and outcome.ok + outcome.failed == 12
    table = summary_table(small_sweep, tmp_path)
    failed = table[table["status"] == "failed"]
    assert set(failed["error_type"]) == {"KilledWorker"}
    assert all("every worker that ran it died" in reason for reason in failed["failure"])
    retried = run_sweep(small_sweep, tmp_path, client=client, retry_failed=True)
    assert (retried.executed, retried.ok) == (outcome.failed, 12)
    _assert_same_runs(small_sweep, tmp_path, serial_dir)
