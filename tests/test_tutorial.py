"""examples/tutorial.py runs as a user runs it (a fresh interpreter), on short runs."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from auvdmpc.results import load_result

TUTORIAL = Path(__file__).resolve().parents[1] / "examples" / "tutorial.py"


def test_tutorial_runs_plots_the_formation_error_and_changes_a_gain(tmp_path: Path) -> None:
    env = {**os.environ, "AUVDMPC_TUTORIAL_DURATION": "10", "AUVDMPC_TUTORIAL_OUT": str(tmp_path)}
    done = subprocess.run(
        [sys.executable, str(TUTORIAL)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    figure = tmp_path / "formation_errors.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    base, base_metrics = load_result(tmp_path / "R_0.01")
    slow, slow_metrics = load_result(tmp_path / "R_1")
    assert base_metrics["duration_s"] == slow_metrics["duration_s"] == 10.0
    assert "R: [0.01, 0.01, 0.01, 0.01, 0.01]" in base.attrs["scenario"]
    assert "R: [1.0, 1.0, 1.0, 1.0, 1.0]" in slow.attrs["scenario"]  # the gain was changed
    assert base_metrics["rms_formation_error_m"] != slow_metrics["rms_formation_error_m"]
    # the tutorial's own recomputation of the steady error agrees with metrics.json
    printed = dict(
        re.findall(r"^(R = [\d.]+): RMS error over the last half ([\d.]+) m", done.stdout, re.M)
    )
    recomputed = re.findall(r"\(recomputed: ([\d.]+) m\)", done.stdout)
    assert list(printed.values()) == recomputed and len(recomputed) == 2
    assert float(printed["R = 1"]) == round(slow_metrics["rms_formation_error_m"], 3)
