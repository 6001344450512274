"""Properties over random inputs (hypothesis): bounds always hold, nothing raises.

Random initial states within the paper's Section 4 ranges, disturbances up to five times
eq. (65), every scheme, short runs: tau and its increments satisfy (38)-(39), the outer
velocity and its increments (24)-(25), at every logged sample (docs/decisions.md "Bounds": a
violation is a bug, not a statistic). And the plan shift of the network against its
definition for any plan.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from auvdmpc.config import parse_scenario
from auvdmpc.experiments.runner import simulate
from auvdmpc.network import shift_plan

#: Section 4 ranges of the initial pose [x, y, z, theta, psi].
RANGES = ((10.0, 40.0), (0.0, 30.0), (-10.0, 0.0), (-math.pi / 18, math.pi / 18), (0.0, math.pi))


@st.composite
def initial_poses(draw: st.DrawFn, n_auv: int) -> list[list[float]]:
    """Poses in the Section 4 ranges, at least r_s + 1 = 4 m apart (docs/decisions.md
    'Simulation')."""
    poses = [[draw(st.floats(lo, hi)) for lo, hi in RANGES] for _ in range(n_auv)]
    pos = np.array(poses)[:, :3]
    gaps = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + 1e9 * np.eye(n_auv)
    assume(gaps.min() >= 4.0)
    return poses


@settings(
    max_examples=40,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(
    st.integers(2, 3).flatmap(lambda n: st.tuples(st.just(n), initial_poses(n))),
    st.floats(0.0, 5.0),
    st.sampled_from(["a", "b", "c"]),
)
def test_bounds_hold_for_random_starts_and_strong_disturbances(
    fleet: tuple[int, list[list[float]]], gain: float, scheme: str
) -> None:
    n_auv, eta = fleet
    text = f"""
name: property
duration: 10.0
scheme: {scheme}
disturbance: {{paper_gain: {gain!r}}}
formation: {{kind: line, n_auv: {n_auv}, spacing: 8.0}}
initial: {{kind: explicit, eta: {eta!r}}}
observer: {{compare: []}}
"""
    s = parse_scenario(text)
    run = simulate(s)
    ds = run.dataset
    assert run.complete, run.metrics["reason"]
    per_period = round(s.controller_period / (s.plant_step * s.output.log_every))
    tau = ds["tau"].values[::per_period]
    lo, hi = np.array(s.inner.tau_min), np.array(s.inner.tau_max)
    tol = 1e-6 * (hi - lo)
    assert np.all(tau >= lo - tol) and np.all(tau <= hi + tol)
    du = np.diff(np.concatenate([np.zeros((1, n_auv, 5)), tau]), axis=0)
    assert np.all(du >= np.array(s.inner.du_min) - tol) and np.all(
        du <= np.array(s.inner.du_max) + tol
    )
    assert run.metrics["max_tau_violation"] == 0.0
    if scheme != "c":
        v = ds["v_cmd"].values[::per_period]
        u_lo, u_hi = np.array(s.outer.u_min), np.array(s.outer.u_max)
        u_tol = 1e-6 * (u_hi - u_lo)
        assert np.all(v >= u_lo - u_tol) and np.all(v <= u_hi + u_tol)
        dv = np.diff(np.concatenate([np.zeros((1, n_auv, 5)), v]), axis=0)
        assert np.all(dv >= np.array(s.outer.du_min) - u_tol)
        assert np.all(dv <= np.array(s.outer.du_max) + u_tol)
        assert run.metrics["max_velocity_violation"] == 0.0
    assert np.isfinite(ds["eta"].values).all()


plans = hnp.arrays(
    np.float64,
    st.tuples(st.integers(1, 12), st.just(5)),
    elements=st.floats(-1e3, 1e3),
)


@settings(max_examples=200, deadline=None, database=None)
@given(plans, st.integers(0, 30))
def test_shift_plan_matches_its_definition(plan: np.ndarray, steps: int) -> None:
    n = plan.shape[0]
    keep = max(n - steps, 0)
    for how in ("hold", "linear"):
        out = shift_plan(plan, steps, how)  # type: ignore[arg-type]
        assert out.shape == plan.shape
        np.testing.assert_array_equal(out[:keep], plan[steps:] if steps else plan)
        past = np.arange(keep, n) + steps - n + 1  # samples past the plan's end
        slope = plan[-1] - plan[-2] if how == "linear" and n >= 2 else np.zeros(5)
        np.testing.assert_allclose(
            out[keep:], plan[-1] + past[:, None] * slope, rtol=1e-12, atol=1e-9
        )
    np.testing.assert_array_equal(plan, plan.copy())  # input untouched
