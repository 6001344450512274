"""Run metrics (docs/metrics.md) on hand-made Datasets with known answers."""

from __future__ import annotations

import numpy as np

from auvdmpc.metrics.run import compute_metrics, settling_time_below
from auvdmpc.results import make_dataset

TAU_MIN = np.array([-200.0, -500.0, -500.0, -7.0, -10.0])
TAU_MAX = np.array([300.0, 500.0, 500.0, 7.0, 10.0])
U_MAX = np.array([1.5, 1.0, 1.0, 0.05, 0.2])


def _dataset(n_t: int = 101, dt: float = 0.1) -> dict:
    t = np.arange(n_t) * dt
    n = 2
    eta = np.zeros((n_t, n, 5))
    eta_des = np.zeros((n_t, n, 5))
    # AUV 2 is 10 m from AUV 1 except between 2 s and 3 s, when it is 2 m away.
    eta[:, 1, 0] = 10.0
    close = (t >= 2.0) & (t < 3.0)
    eta[close, 1, 0] = 2.0
    eta_des[:, 1, 0] = 10.0
    # AUV 1 has a position error 1 m until 4 s, then 0.1 m
    eta[:, 0, 1] = np.where(t < 4.0, 1.0, 0.1)
    tau = np.zeros((n_t, n, 5))
    tau[50, 0, 0] = 300.5  # 0.5 N above tau_max
    tau[60, 1, 4] = -10.25  # 0.25 N m below tau_min
    v_cmd = np.zeros((n_t, n, 5))
    nu = np.zeros((n_t, n, 5))
    nu[10, 0, 0] = 1.6  # realised excess 0.1 m/s, command within bounds
    n_p = 10
    arrays = {
        "eta": eta,
        "nu": nu,
        "tau": tau,
        "tau_d": np.ones((n_t, n, 5)),
        "tau_d_hat": np.ones((n_t, n, 5)),
        "tau_d_hat_all": np.ones((1, n_t, n, 5)),
        "eta_ref": np.zeros((n_t, 5)),
        "eta_des": eta_des,
        "v_cmd": v_cmd,
        "qp_time": np.full((n_p, n, 2), 1e-5),
        "qp_iterations": np.ones((n_p, n, 2), dtype=np.int32),
        "qp_status": np.ones((n_p, n, 2), dtype=np.int8),
        "active_set": np.zeros((n_p, n, 2), dtype=np.int32),
        "slack": np.zeros((n_p, n)),
        "controller_time": np.full((n_p, n), 1e-4),
        "n_ca_constraints": np.zeros((n_p, n), dtype=np.int32),
        "stale_neighbours": np.zeros((n_p, n), dtype=np.int16),
    }
    arrays["qp_status"][3, 1, 0] = 0
    arrays["qp_status"][5, 0, 1] = arrays["qp_status"][6, 0, 1] = 2  # solved at 1e-6
    attrs = {
        "scheme": "a",
        "r_s": 3.0,
        "r_d": 6.0,
        "tau_min": TAU_MIN,
        "tau_max": TAU_MAX,
        "u_v_min": -U_MAX,
        "u_v_max": U_MAX,
        "simulated_time": n_t * dt,
        "complete": True,
    }
    ds = make_dataset(
        time=t,
        period=np.arange(n_p) * 1.0,
        n_auv=n,
        observers=["fteso"],
        arrays=arrays,
        attrs=attrs,
    )
    return {"ds": ds, "t": t}


def test_metrics_have_the_known_values() -> None:
    m = compute_metrics(_dataset()["ds"])
    assert m["min_pair_distance_m"] == np.float64(np.hypot(2.0, 1.0)) or np.isclose(
        m["min_pair_distance_m"], np.hypot(2.0, 1.0)
    )
    assert np.isclose(m["time_below_safe_distance_s"], 1.0)
    assert np.isclose(m["max_tau_violation"], 0.5)
    assert m["max_velocity_violation"] == 0.0
    assert np.isclose(m["max_realised_velocity_excess"], 0.1)
    assert np.isclose(m["settling_time_s"], 4.0)
    assert np.isclose(m["rms_formation_error_m"], np.sqrt(0.1**2 / 2))
    assert np.isclose(m["max_formation_error_m"], 0.1)
    assert m["qp_solves"] == 40
    assert m["qp_fallbacks"] == 1
    assert m["qp_relaxed_solves"] == 2
    assert np.isclose(m["controller_time_s"], 2e-3)
    assert m["observers"]["fteso"]["rms_e2"] == 0.0


def test_settling_time_never_reached_is_nan() -> None:
    t = np.arange(5.0)
    assert np.isnan(settling_time_below(t, np.array([1.0, 1.0, 1.0, 1.0, 1.0]), 0.5))
    assert settling_time_below(t, np.zeros(5), 0.5) == 0.0
    assert settling_time_below(t, np.array([1.0, 0.0, 1.0, 0.0, 0.0]), 0.5) == 3.0
