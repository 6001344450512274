"""Small synthetic result Datasets that follow docs/results.md exactly, for tests.

The data are not a simulation: every vehicle converges exponentially from an initial pose
to its desired pose ``eta_des = eta_r + r_if`` on the helix of eq. (66) of Zhang et al.
(2023), velocities follow from the poses through the kinematics of eq. (3) (roll removed),
forces stay inside the Section 4 bounds, the compound disturbance is the one docs/decisions.md
"Vehicle" derives for a uniform 0.8 plant scale (``tau_d = 0.25 tau + 1.25 tau_c`` with
``tau_c`` of eq. (65)), and the observer estimates converge to it at different rates. What
the figures and the report need is there and has known values: the minimum distance of the
designed close pair, the bounds, the observer ordering and the solver statistics.

Use :func:`synthetic_result` for one run and :func:`synthetic_runs` for the three schemes.
"""

from __future__ import annotations

from importlib.resources import files

import numpy as np
import xarray as xr
import yaml
from numpy.typing import NDArray

from auvdmpc.results import make_dataset

FloatArray = NDArray[np.float64]

#: Section 4 bounds (docs/decisions.md "Bounds").
TAU_MIN = np.array([-200.0, -500.0, -500.0, -7.0, -10.0])
TAU_MAX = np.array([300.0, 500.0, 500.0, 7.0, 10.0])
U_V_MAX = np.array([1.5, 1.0, 1.0, 0.05, 0.2])

#: Diamond offsets r_if of Section 4 (earth frame).
DIAMOND = np.array(
    [
        [0.0, 0.0, 6.5, 0.0, 0.0],
        [0.0, -7.5, 0.0, 0.0, 0.0],
        [0.0, 0.0, -6.5, 0.0, 0.0],
        [0.0, 7.5, 0.0, 0.0, 0.0],
    ]
)

#: Observer names in the order a run logs them (active first, then ``observer.compare``).
OBSERVERS = ("fteso", "eso", "fteso68")

#: Time constant [s] of each scheme's convergence to the formation (a fastest, as claimed).
SCHEME_TIME_CONSTANT = {"a": 6.0, "b": 10.0, "c": 14.0}

#: Time [s] at which the designed close pair (AUV1, AUV2) comes closest.
CLOSEST_APPROACH_TIME = 8.0


def helix_reference(t: FloatArray) -> FloatArray:
    """Virtual leader of eq. (66) with theta_r, psi_r from the path tangent, shape (T, 5)."""
    omega = 0.005 * np.pi
    ref = np.empty((t.size, 5))
    ref[:, 0] = 30.0 * np.cos(omega * t)
    ref[:, 1] = 30.0 * np.sin(omega * t)
    ref[:, 2] = -0.05 * t - 3.0
    dx = -30.0 * omega * np.sin(omega * t)
    dy = 30.0 * omega * np.cos(omega * t)
    dz = np.full_like(t, -0.05)
    ref[:, 3] = np.arctan2(-dz, np.hypot(dx, dy))
    ref[:, 4] = np.unwrap(np.arctan2(dy, dx))
    return ref


def body_velocity(eta: FloatArray, t: FloatArray) -> FloatArray:
    """Body velocities ``nu`` of poses ``eta`` (T, N, 5) by inverting eq. (3) with phi = 0."""
    rates = np.gradient(eta, t, axis=0)
    theta = eta[..., 3]
    psi = eta[..., 4]
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    xd, yd, zd = rates[..., 0], rates[..., 1], rates[..., 2]
    # [u v w] = Ry(theta)^T Rz(psi)^T [x' y' z'].
    a = cp * xd + sp * yd
    nu = np.empty_like(eta)
    nu[..., 0] = ct * a - st * zd
    nu[..., 1] = -sp * xd + cp * yd
    nu[..., 2] = st * a + ct * zd
    nu[..., 3] = rates[..., 3]
    nu[..., 4] = rates[..., 4] * ct
    return nu


def paper_disturbance(t: FloatArray, nu: FloatArray) -> FloatArray:
    """External disturbance tau_c of eq. (65) for velocities ``nu`` (T, N, 5)."""
    tau_c = np.empty_like(nu)
    sign = np.sign(nu)
    tt = t[:, None]
    tau_c[..., 0] = 0.1 * sign[..., 0] + 0.2 * np.sin(0.1 * tt)
    tau_c[..., 1] = 0.1 * sign[..., 1] + 0.3 * np.sin(0.3 * tt)
    tau_c[..., 2] = 0.08 * sign[..., 2] + 0.2 * np.sin(0.5 * tt)
    tau_c[..., 3] = 0.02 * sign[..., 3] + 0.1 * np.sin(0.3 * tt)
    tau_c[..., 4] = 0.05 * sign[..., 4] + 0.1 * np.sin(0.3 * tt)
    return tau_c


def scenario_yaml(scheme: str, seed: int, duration: float, collision_avoidance: bool) -> str:
    """The shipped paper scenario with this run's scheme, seed, duration and CA switch."""
    text = files("auvdmpc").joinpath("config/scenarios/paper.yaml").read_text(encoding="utf-8")
    scenario = yaml.safe_load(text)
    scenario.update(name="synthetic", scheme=scheme, seed=seed, duration=duration)
    scenario["outer"]["collision"]["enabled"] = collision_avoidance
    return yaml.safe_dump(scenario, sort_keys=False)


def synthetic_result(
    scheme: str = "a",
    *,
    collision_avoidance: bool = True,
    duration: float = 30.0,
    log_step: float = 0.1,
    controller_period: float = 0.5,
    closest_distance: float | None = None,
    seed: int = 0,
) -> xr.Dataset:
    """One synthetic run of four AUVs in the diamond formation.

    Parameters
    ----------
    scheme
        ``"a"``, ``"b"`` or ``"c"``; sets the convergence time constant, whether an observer
        runs (not in scheme c, whose ``tau_d_hat`` is 0 and ``v_cmd`` NaN) and which QPs run.
    collision_avoidance
        Stored in the attributes; also the default of ``closest_distance``.
    duration, log_step, controller_period
        Logged span, logging step and controller period [s].
    closest_distance
        Distance [m] AUV1 and AUV2 reach at :data:`CLOSEST_APPROACH_TIME`; every other
        pair stays near its formation distance (at least 9 m). Default 1.5 m without
        collision avoidance (below r_s = 3 m) and 3.4 m with it.
    seed
        Seed of the small perturbations (initial poses, solver times).

    Returns
    -------
    xarray.Dataset
        Built by :func:`auvdmpc.results.make_dataset` with every variable of
        docs/results.md and the attributes it lists.
    """
    if scheme not in SCHEME_TIME_CONSTANT:
        raise ValueError(f"scheme: expected one of 'a', 'b', 'c', got {scheme!r}")
    if closest_distance is None:
        closest_distance = 3.4 if collision_avoidance else 1.5
    rng = np.random.default_rng(seed)
    n_auv = DIAMOND.shape[0]
    time = np.arange(round(duration / log_step) + 1, dtype=np.float64) * log_step
    period = np.arange(round(duration / controller_period), dtype=np.float64) * controller_period
    n_t, n_p = time.size, period.size

    eta_ref = helix_reference(time)
    eta_des = eta_ref[:, None, :] + DIAMOND[None, :, :]
    # A common initial displacement keeps the pairs apart while converging; the close
    # pair is then made explicit by a bump of AUV1 towards AUV2.
    initial_error = np.array([4.0, -3.0, -2.0, 0.1, 0.8]) + rng.uniform(-0.3, 0.3, (n_auv, 5))
    decay = np.exp(-time / SCHEME_TIME_CONSTANT[scheme])
    eta = eta_des + initial_error[None, :, :] * decay[:, None, None]
    if scheme == "c":
        eta[..., :3] += 0.3 * np.sin(0.2 * time)[:, None, None] * (1.0 - decay)[:, None, None]
    gap = eta[:, 1, :3] - eta[:, 0, :3]
    k_c = int(np.argmin(np.abs(time - CLOSEST_APPROACH_TIME)))
    shrink = 1.0 - closest_distance / np.linalg.norm(gap[k_c])
    bump = np.exp(-(((time - time[k_c]) / 6.0) ** 2))
    eta[:, 0, :3] += shrink * bump[:, None] * gap

    nu = body_velocity(eta, time)
    nu_des = body_velocity(eta_des, time)
    v_cmd = np.full_like(nu, np.nan) if scheme == "c" else np.clip(nu_des, -U_V_MAX, U_V_MAX)

    held = np.floor(time / controller_period) * controller_period
    mid, half = 0.5 * (TAU_MAX + TAU_MIN), 0.5 * (TAU_MAX - TAU_MIN)
    phase = np.arange(n_auv)[None, :, None] + 0.7 * np.arange(5)[None, None, :]
    tau = mid + half * (
        0.6 * np.sin(0.3 * held[:, None, None] + phase) * np.exp(-held / 15.0)[:, None, None]
        + 0.2 * np.sin(0.05 * held[:, None, None] + 2.0 * phase)
    )
    tau_d = 0.25 * tau + 1.25 * paper_disturbance(time, nu)

    # FTESO (7) settles fastest, ESO (67) slowest (the paper's Figure 4 ordering).
    settle = {"fteso": 1.5, "fteso68": 3.0, "eso": 5.0}
    tau_d_hat_all = np.empty((len(OBSERVERS), n_t, n_auv, 5))
    for o, name in enumerate(OBSERVERS):
        ramp = np.clip(1.0 - time / settle[name], 0.0, None) ** 2
        floor = 1e-3 * (1.0 + o) * rng.standard_normal((n_t, n_auv, 5))
        tau_d_hat_all[o] = tau_d - tau_d[0] * ramp[:, None, None] + floor
    tau_d_hat = np.zeros_like(tau_d) if scheme == "c" else tau_d_hat_all[0].copy()

    loops_run = np.array([True, scheme != "c"])
    qp_status = np.where(loops_run, 1, -1)[None, None, :] * np.ones((n_p, n_auv, 1), dtype=int)
    qp_status[3, 2, 0] = 0  # one fallback, so the statistics see every status
    mean_solve = {"a": 2e-4, "b": 1e-3, "c": 8e-4}[scheme]
    qp_time = mean_solve * rng.lognormal(0.0, 0.3, (n_p, n_auv, 2))
    qp_time[qp_status == -1] = np.nan
    qp_iterations = np.where(qp_status >= 0, rng.integers(1, 12, (n_p, n_auv, 2)), 0)
    active_set = np.where(qp_status >= 0, rng.integers(0, 6, (n_p, n_auv, 2)), 0)
    controller_time = np.nansum(qp_time, axis=2) + 5e-5
    n_ca = np.zeros((n_p, n_auv), dtype=int)
    if collision_avoidance:
        n_ca[(period > CLOSEST_APPROACH_TIME - 4.0) & (period < CLOSEST_APPROACH_TIME + 4.0)] = 2
    arrays = {
        "eta": eta,
        "nu": nu,
        "tau": tau,
        "tau_d": tau_d,
        "tau_d_hat": tau_d_hat,
        "tau_d_hat_all": tau_d_hat_all,
        "eta_ref": eta_ref,
        "eta_des": eta_des,
        "v_cmd": v_cmd,
        "qp_time": qp_time,
        "qp_iterations": qp_iterations,
        "qp_status": qp_status,
        "active_set": active_set,
        "slack": np.zeros((n_p, n_auv)),
        "controller_time": controller_time,
        "n_ca_constraints": n_ca,
        "stale_neighbours": np.zeros((n_p, n_auv), dtype=int),
    }
    attrs = {
        "scenario": scenario_yaml(scheme, seed, duration, collision_avoidance),
        "scheme": scheme,
        "seed": seed,
        "auvdmpc_version": "synthetic",
        "complete": 1,
        "reason": "",
        "controller_period": controller_period,
        "plant_step": 0.01,
        "r_s": 3.0,
        "r_d": 6.0,
        "collision_avoidance": collision_avoidance,
        "tau_min": TAU_MIN,
        "tau_max": TAU_MAX,
        "u_v_min": -U_V_MAX,
        "u_v_max": U_V_MAX,
    }
    return make_dataset(
        time=time, period=period, n_auv=n_auv, observers=list(OBSERVERS), arrays=arrays, attrs=attrs
    )


def synthetic_runs(duration: float = 30.0) -> dict[str, xr.Dataset]:
    """Schemes (a), (b), (c) with collision avoidance, keyed by the paper's scheme labels."""
    return {
        "(a) FTESO + dual loop + Laguerre": synthetic_result("a", duration=duration, seed=1),
        "(b) FTESO + dual loop": synthetic_result("b", duration=duration, seed=2),
        "(c) single-loop DMPC": synthetic_result("c", duration=duration, seed=3),
    }
