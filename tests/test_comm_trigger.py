"""Event-triggered broadcasting (docs/communication.md "Event trigger")."""

from __future__ import annotations

import numpy as np
import pytest

from auvdmpc.comm.trigger import EventTrigger, TriggerSettings
from auvdmpc.network import shift_plan

NP = 20
TS = 0.5


def line_plan(k: int, speed: float = 1.2, x0: float = 0.0) -> np.ndarray:
    """Plan of period k of a vehicle on a straight line at constant speed."""
    t = TS * (k + np.arange(1, NP + 1))
    y = np.zeros((NP, 5))
    y[:, 0] = x0 + speed * t
    y[:, 2] = -5.0
    return y


def test_threshold_zero_sends_every_time() -> None:
    trig = EventTrigger(TriggerSettings(threshold=0.0))
    for k in range(5):
        assert trig.should_send(k, line_plan(k))
        trig.sent(k, line_plan(k))


def test_a_plan_the_receivers_extrapolate_exactly_is_sent_only_as_a_heartbeat() -> None:
    # from age 2 on receivers continue the plan linearly: exact for a straight line; at
    # age 1 they hold its last sample, v Ts = 0.6 m short (below the threshold here)
    trig = EventTrigger(TriggerSettings(threshold=0.65, max_silence=8))
    sent = []
    for k in range(30):
        if trig.should_send(k, line_plan(k)):
            sent.append(k)
            trig.sent(k, line_plan(k))
    assert sent == [0, 8, 16, 24]
    # one period old: the receivers hold the last sample, 1.2 * 0.5 = 0.6 m short at the end
    trig = EventTrigger(TriggerSettings(threshold=0.5, max_silence=50))
    trig.sent(0, line_plan(0))
    assert trig.should_send(1, line_plan(1))
    assert trig.last_drift == pytest.approx(0.6)


def test_a_jump_beyond_the_threshold_is_sent_and_the_drift_is_the_receivers_error() -> None:
    settings = TriggerSettings(threshold=0.5, max_silence=100)
    trig = EventTrigger(settings)
    trig.sent(0, line_plan(0))
    for k in range(2, 6):
        assert not trig.should_send(k, line_plan(k))
        assert trig.last_drift == pytest.approx(0.0, abs=1e-12)
    moved = line_plan(6, x0=0.4)
    assert not trig.should_send(6, moved)
    assert trig.last_drift == pytest.approx(0.4)
    moved = line_plan(6, x0=0.7)
    assert trig.should_send(6, moved)
    # the drift is what a receiver shifting the last plan (linear past its end) would miss
    rx = shift_plan(line_plan(0), 6, "linear")
    assert trig.last_drift == pytest.approx(np.linalg.norm(rx[:, :3] - moved[:, :3], axis=1).max())


def test_bad_settings() -> None:
    with pytest.raises(ValueError, match="threshold"):
        TriggerSettings(threshold=-1.0)
    with pytest.raises(ValueError, match="max_silence"):
        TriggerSettings(max_silence=0)
    with pytest.raises(ValueError, match="extrapolation"):
        TriggerSettings(extrapolation="cubic")  # type: ignore[arg-type]
