"""The scenario's comm section: validation, the default untouched, and runs over a link
logged and counted (docs/communication.md, docs/scenario.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import auvdmpc
from auvdmpc.config import ScenarioError, load_scenario, scenario_from_mapping
from auvdmpc.config.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[1]
COMM_EXAMPLES = sorted((ROOT / "examples" / "comm").glob("*.yaml"))


def test_default_has_no_link_and_examples_validate() -> None:
    paper = auvdmpc.builtin_scenario("paper")
    assert paper.comm.is_default and paper.comm.bit_rate == 0.0
    assert [p.name for p in COMM_EXAMPLES] == [
        "acoustic_500bps.yaml",
        "acoustic_80bps.yaml",
        "event_triggered.yaml",
    ]
    for path in COMM_EXAMPLES:
        assert not load_scenario(path).comm.is_default
    assert len(load_sweep(ROOT / "examples" / "sweeps" / "bandwidth.yaml").runs) == 18 * 50


@pytest.mark.parametrize(
    ("comm", "where"),
    [
        ({"channel": "radio"}, "comm.channel"),
        ({"channel": "acoustic", "acoustic": {"bit_rate": 0.0}}, "comm.acoustic.bit_rate"),
        ({"channel": "acoustic", "acoustic": {"max_payload": 16}}, "comm.acoustic.max_payload"),
        ({"channel": "acoustic", "acoustic": {"order": [1, 2, 2, 4]}}, "comm.acoustic.order"),
        ({"channel": "acoustic", "acoustic": {"slot": 0.1}}, "comm.acoustic.slot"),
        (
            {"channel": "acoustic", "acoustic": {"loss_range": [50.0, 10.0]}},
            "comm.acoustic.loss_range",
        ),
        ({"trigger": {"threshold": -0.1}}, "comm.trigger.threshold"),
        ({"trigger": {"max_silence": 0}}, "comm.trigger.max_silence"),
        ({"bogus": 1}, "comm.bogus"),
    ],
)
def test_bad_comm_fields_name_the_field(comm: dict, where: str) -> None:
    with pytest.raises(ScenarioError, match=where.replace(".", r"\.")):
        scenario_from_mapping({"name": "x", "comm": comm})


def test_link_faults_and_a_link_together_are_rejected() -> None:
    with pytest.raises(ScenarioError, match=r"faults\.comm"):
        scenario_from_mapping(
            {
                "name": "x",
                "comm": {"channel": "acoustic"},
                "faults": {"comm": {"loss_probability": 0.1}},
            }
        )


def test_acoustic_run_logs_counts_and_never_exceeds_the_bit_rate() -> None:
    scenario = scenario_from_mapping(
        {"name": "x", "duration": 40.0, "comm": {"channel": "acoustic"}}
    )
    run = auvdmpc.simulate(scenario)
    ds, m = run.dataset, run.metrics
    assert ds.attrs["channel_bit_rate"] == 500.0
    sent = ds["bytes_sent"].values
    # the fleet's bits on the wire per period, read from the log, within the channel's rate
    assert (8.0 * sent.sum(axis=1) / 0.5 <= 500.0 + 1e-9).all()
    # a 32-byte frame and a 64-bit header per packet
    assert sent.sum() == pytest.approx(ds["messages_sent"].values.sum() * (32 + 8), abs=40)
    n = ds.sizes["auv"]
    received = ds["messages_received"].values.sum() + ds["messages_lost"].values.sum()
    assert received <= (n - 1) * ds["messages_sent"].values.sum()
    assert m["channel_utilisation"] == pytest.approx(8 * sent.sum() / 40.0 / 500.0)
    assert 1 < ds["plan_age"].values.max() < 20  # plans are seconds old, and used
    assert m["min_pair_distance_m"] > ds.attrs["r_s"]


def test_ideal_periodic_encoded_run_uses_decoded_plans() -> None:
    base = {"name": "x", "duration": 20.0}
    raw = auvdmpc.simulate(scenario_from_mapping(base))
    coded = auvdmpc.simulate(scenario_from_mapping({**base, "comm": {"encode": True}}))
    assert "bytes_sent" not in raw.dataset and "channel_bit_rate" not in raw.dataset.attrs
    ds = coded.dataset
    assert (ds["bytes_sent"].values == 32).all() and ds.attrs["channel_bit_rate"] == 0.0
    # the formation barely notices the codec's centimetres
    gap = np.abs(ds["eta"].values - raw.dataset["eta"].values).max()
    assert 0 < gap < 0.5
