"""``auvdmpc validate`` and ``auvdmpc scenario``: exit codes and one-line error messages."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from auvdmpc import cli
from auvdmpc.config import ScenarioError, builtin_scenario, builtin_scenario_text, load_scenario

REPO = Path(__file__).resolve().parents[1]
INVALID = Path(__file__).resolve().parent / "data" / "invalid"
PAPER_FILE = REPO / "src" / "auvdmpc" / "config" / "scenarios" / "paper.yaml"
EXAMPLES = REPO / "examples"

#: Every invalid file: the field path the error must name (None: the document itself) and
#: a piece of text the message must contain.
INVALID_CASES: dict[str, tuple[str | None, str]] = {
    "adjacency_not_binary.yaml": ("topology.adjacency[0][3]", "less than or equal to 1"),
    "adjacency_self_loop.yaml": ("topology.adjacency", "self-loop at AUV 2"),
    "adjacency_shape.yaml": ("topology.adjacency", "N x N"),
    "alpha1_low.yaml": ("observer.alpha1", "(2/3, 1)"),
    "alpha1_one.yaml": ("observer.alpha1", "(2/3, 1)"),
    "bad_backend.yaml": ("solver.backend", "'osqp'"),
    "bad_scheme.yaml": ("scheme", "'a', 'b' or 'c'"),
    "bad_vehicle_override.yaml": ("vehicle.overrides.mass", "-185"),
    "binary.yaml": (None, "not a UTF-8 text file"),
    "bounds_exclude_zero.yaml": ("outer.u_min", "u_min[0] (u) = 0.5"),
    "circle_too_tight.yaml": ("formation.spacing", "AUVs 11 and 12 are 1.55 m apart"),
    "comments_only.yaml": (None, "empty"),
    "commitment_under_scheme_c.yaml": ("comm.commitment", "with scheme 'c'; allowed: 0"),
    "commitment_without_tdma.yaml": ("comm.commitment", "only on an acoustic TDMA channel"),
    "control_character.yaml": (None, "invalid YAML at line 2: unacceptable character #x0001"),
    "crowded_initial_box.yaml": ("initial.min_separation", "200 AUVs"),
    "diamond_five.yaml": ("formation.n_auv", "exactly 4"),
    "duplicate_key.yaml": (None, "line 5, column 1: duplicate key 'outer'"),
    "empty.yaml": (None, "empty"),
    "exchanges_per_step_two.yaml": (
        "topology.exchanges_per_step",
        "2 exchanges per period are not implemented; allowed: 1",
    ),
    "fault_bad_extrapolation.yaml": (
        "faults.comm.stale_extrapolation",
        "'hold', 'linear' or 'mission'",
    ),
    "fault_degrade_dof.yaml": ("faults.actuation.degrade[0].dof", "less than or equal to 4"),
    "fault_degrade_fraction.yaml": (
        "faults.actuation.degrade[0].fraction",
        "less than or equal to 1",
    ),
    "fault_dropout_reversed.yaml": ("faults.sensing.dropout.end", "not after start = 50"),
    "fault_dropout_unknown_auv.yaml": ("faults.sensing.dropout.auv", "AUV 9; allowed: 1..4"),
    "fault_loss_above_one.yaml": ("faults.comm.loss_probability", "less than or equal to 1"),
    "fault_missing_field.yaml": ("faults.comm.link_down[0].at", "required"),
    "fault_missing_link.yaml": ("faults.comm.link_down[0]", "AUV 3 does not hear AUV 1"),
    "fault_negative_delay.yaml": ("faults.comm.delay_periods", "greater than or equal to 0"),
    "fault_qp_period_out_of_range.yaml": (
        "faults.numerical.fail_qp_at[0].period",
        "allowed: 0..19",
    ),
    "fault_stop_after_end.yaml": ("faults.actuation.stop[0].at", "allowed: 0..duration = 100 s"),
    "fault_unknown_auv.yaml": ("faults.actuation.degrade[0].auv", "AUV 7; allowed: 1..4"),
    "fault_unknown_key.yaml": ("faults.comm.loss_probabilty", "did you mean 'loss_probability'?"),
    "hears_leader_length.yaml": ("topology.hears_leader", "3 entries"),
    "huge_fleet.yaml": ("formation.n_auv", "GB"),
    "inf_bound.yaml": ("inner.tau_max[2]", "finite number (got inf)"),
    "inf_duration.yaml": ("duration", "finite"),
    "initial_count.yaml": ("initial.eta", "2 states"),
    "initial_too_close.yaml": ("initial.eta", "AUVs 2 and 3 start 2 m apart"),
    "inner_nc_above_np.yaml": ("inner.Nc", "12 is larger than Np = 10"),
    "invalid_yaml.yaml": (None, "invalid YAML at line 5"),
    "laguerre_M_zero.yaml": ("inner.laguerre.M[1]", "greater than or equal to 1"),
    "laguerre_a_negative.yaml": ("inner.laguerre.a[2]", "greater than or equal to 0"),
    "laguerre_a_one.yaml": ("outer.laguerre.a[1]", "less than 1"),
    "long_run_many_auvs.yaml": ("formation.n_auv", "would need about 24.2 GB"),
    "min_above_max.yaml": ("inner.tau_min", "above tau_max[0] (X) = 300"),
    "missing_laguerre_M.yaml": ("outer.laguerre.M", "required"),
    "missing_name.yaml": ("name", "required"),
    "missing_waypoints.yaml": ("reference.waypoints", "required"),
    "nan_weight.yaml": ("outer.Q_f[1]", "finite"),
    "nc_above_np.yaml": ("outer.Nc", "30 is larger than Np = 20"),
    "negative_duration.yaml": ("duration", "greater than 0 (got -60.0)"),
    "negative_period.yaml": ("controller_period", "greater than 0"),
    "negative_seed.yaml": ("seed", "greater than or equal to 0"),
    "negative_weight.yaml": ("outer.Q_n[2]", "greater than 0"),
    "nested_too_deep.yaml": (None, "nested too deeply"),
    "nonpositive_weight.yaml": ("inner.R[1]", "greater than 0"),
    "not_a_mapping.yaml": (None, "mapping"),
    "nul_bytes.yaml": (None, "binary"),
    "offsets_count.yaml": ("formation.offsets", "3 offsets for n_auv = 4"),
    "offsets_same_slot.yaml": ("formation.offsets", "AUVs 2 and 4 share the slot"),
    "offsets_too_close.yaml": ("formation.offsets", "AUVs 1 and 2 are 2 m apart"),
    "output_stream_zero.yaml": ("output.stream_above_mb", "greater than 0"),
    "output_timings_text.yaml": ("output.timings", "valid boolean (got 'no')"),
    "plant_step_not_dividing.yaml": ("plant_step", "does not divide"),
    "plant_step_too_large.yaml": ("plant_step", "0.02"),
    "random_range_reversed.yaml": ("initial.y", "lo > hi"),
    "rs_above_rd.yaml": ("outer.collision.r_d", "6 is not larger than r_s = 7"),
    "rs_equals_rd.yaml": ("outer.collision.r_d", "r_d > r_s"),
    "short_vector.yaml": ("outer.u_max", "expected 5 values, got 4"),
    "unknown_key_nested.yaml": ("outer.Ncc", "unknown key 'Ncc' in outer; did you mean 'Nc'?"),
    "unknown_key_top.yaml": ("outr", "unknown key 'outr' at top level; did you mean 'outer'?"),
    "unknown_vehicle_override.yaml": ("vehicle.overrides.mas", "did you mean 'mass'?"),
    "unreachable_auv.yaml": ("topology", "[3, 4] cannot be reached"),
    "wrong_type_bool.yaml": ("disturbance.paper", "valid boolean"),
    "wrong_type_duration.yaml": ("duration", "valid number (got 'long')"),
    "wrong_type_n_auv.yaml": ("formation.n_auv", "valid integer (got 4.5)"),
    "wrong_type_section.yaml": ("outer", "mapping"),
    "wrong_type_vector.yaml": ("outer.Q_f", "expected a list of values"),
    "zero_controller_period.yaml": ("controller_period", "greater than 0 (got 0.0)"),
    "zero_plant_step.yaml": ("plant_step", "greater than 0"),
}


def test_every_invalid_file_has_an_expectation() -> None:
    assert sorted(p.name for p in INVALID.iterdir()) == sorted(INVALID_CASES)
    assert len(INVALID_CASES) >= 40


@pytest.mark.parametrize("name", sorted(INVALID_CASES))
def test_invalid_file_error_names_the_field(name: str) -> None:
    field, text = INVALID_CASES[name]
    with pytest.raises(ScenarioError) as info:
        load_scenario(INVALID / name)
    assert info.value.field == field
    assert text in str(info.value)
    if field is not None:
        assert f"{field}" in str(info.value)


@pytest.mark.parametrize("name", sorted(INVALID_CASES))
def test_validate_exits_2_with_one_line(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    field, text = INVALID_CASES[name]
    assert cli.main(["validate", str(INVALID / name)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith("error: ") and err.endswith("\n") and err.count("\n") == 1
    assert text in err and (field is None or field in err)
    assert name in err  # the file is named


@pytest.mark.parametrize("name", sorted(INVALID_CASES))
def test_run_exits_2_and_writes_nothing(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    field, text = INVALID_CASES[name]
    out = tmp_path / "out"
    assert cli.main(["run", str(INVALID / name), "--out", str(out), "--quiet"]) == 2
    stdout, err = capsys.readouterr()
    assert stdout == "" and err.startswith("error: ") and err.count("\n") == 1
    assert text in err and (field is None or field in err)
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("options", "field", "text"),
    [
        (["--duration", "0.33"], "controller_period", "longer than duration = 0.33 s"),
        (
            ["--scheme", "c", "--duration", "2"],
            "comm.commitment",
            "0.75 with scheme 'c'; allowed: 0",
        ),
    ],
)
def test_run_options_that_make_the_scenario_invalid_exit_2(
    options: list[str],
    field: str,
    text: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """A valid file made invalid by a run option is the user's error: one line naming the
    field (it was 'internal error (ValidationError)' before), nothing written."""
    out = tmp_path / "out"
    argv = ["run", str(EXAMPLES / "comm" / "acoustic_80bps.yaml"), *options, "--out", str(out)]
    assert cli.main([*argv, "--quiet"]) == 2
    stdout, err = capsys.readouterr()
    assert stdout == "" and err.startswith("error: ") and err.count("\n") == 1
    assert field in err and text in err and "internal error" not in err
    assert not out.exists()


def test_validate_paper(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["validate", str(PAPER_FILE)]) == 0
    out, err = capsys.readouterr()
    assert out == "OK: paper (4 AUVs, scheme a, 600 s)\n" and err == ""


@pytest.mark.parametrize(
    "argv",
    [["validate", "no-such-file.yaml"], ["validate", str(INVALID)]],
)
def test_unreadable_file_exits_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: cannot read ") and err.count("\n") == 1


@pytest.mark.parametrize("argv", [[], ["bogus"], ["validate"], ["scenario"], ["validate", "-x"]])
def test_usage_errors_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("error: ") and err.count("\n") == 1


def test_help_and_version_exit_0(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--help"]) == 0
    assert "validate" in capsys.readouterr().out
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("auvdmpc ")


def test_internal_error_exits_1(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def broken(_: object) -> None:
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(cli, "load_scenario", broken)
    assert cli.main(["validate", str(PAPER_FILE)]) == 1
    err = capsys.readouterr().err
    assert err == "error: internal error (RuntimeError): boom second line; please report it\n"


def test_interrupt_exits_130(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def interrupted(_: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "load_scenario", interrupted)
    assert cli.main(["validate", str(PAPER_FILE)]) == 130
    assert capsys.readouterr().err == "error: interrupted\n"


def test_scenario_list_and_show(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["scenario", "list"]) == 0
    assert capsys.readouterr().out.split() == ["paper", "paper-literal"]
    for name in ("paper", "paper-literal"):
        assert cli.main(["scenario", "show", name]) == 0
        shown = capsys.readouterr().out
        assert shown == builtin_scenario_text(name)
        assert load_scenario(shown) == builtin_scenario(name)


def test_scenario_show_unknown(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["scenario", "show", "papr"]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'paper'?" in err and err.count("\n") == 1


def test_subcommands_are_registered_in_one_place(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def register_echo(subparsers: argparse._SubParsersAction[cli._Parser]) -> None:
        parser = subparsers.add_parser("echo")
        parser.add_argument("word")
        parser.set_defaults(handler=lambda args: print(args.word) or 0)

    monkeypatch.setattr(cli, "SUBCOMMANDS", (*cli.SUBCOMMANDS, register_echo))
    assert cli.main(["echo", "hi"]) == 0
    assert capsys.readouterr().out == "hi\n"


@pytest.mark.parametrize(
    ("path", "status"),
    [
        (PAPER_FILE, 0),
        (INVALID / "binary.yaml", 2),
        (INVALID / "unknown_key_top.yaml", 2),
    ],
)
def test_subprocess_has_no_traceback(path: Path, status: int) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "auvdmpc.cli", "validate", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == status
    assert "Traceback" not in done.stderr
    if status:
        assert done.stdout == "" and done.stderr.count("\n") == 1
        assert done.stderr.startswith("error: ")
    else:
        assert done.stdout.startswith("OK: paper") and done.stderr == ""
