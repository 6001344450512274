"""ObserverBank: a fleet's observers in one compiled call, equal to each observer's own run.

The reference is every observer advanced on its own with :meth:`DisturbanceObserver.run`
(which tests/test_observers.py checks against DOP853 and the error dynamics (8)); the bank
must reproduce it bit for bit, keep the observer objects' states current, and reject bad
input without changing any state.
"""

from __future__ import annotations

import numpy as np
import pytest

from auvdmpc.observers import ObserverGains, make_observer
from auvdmpc.observers.bank import ObserverBank
from auvdmpc.vehicle import remus100, torpedo

DT = 0.01
KINDS = ("fteso", "eso", "fteso68")


def fleet_signals(n_vehicles: int, n_steps: int, seed: int = 3):
    """Smooth, distinct per-vehicle measurement sequences (n_steps, N, 5) and held forces."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_steps)[:, None, None] * DT
    phase = rng.uniform(0, np.pi, (1, n_vehicles, 5))
    nu = 0.3 * np.sin(0.7 * t + phase) + rng.uniform(-0.2, 0.2, (1, n_vehicles, 5))
    eta = np.cumsum(nu, axis=0) * DT + rng.uniform(-1, 1, (1, n_vehicles, 5))
    eta[..., 3] = 0.2 * np.sin(0.3 * t[..., 0] + phase[..., 3])  # pitch within range
    tau = rng.uniform(-20, 20, (n_vehicles, 5))
    return nu, eta, tau


def make_fleet(n_vehicles: int, params=None):
    """Three observers per vehicle (fteso, eso, fteso68), gains differing per vehicle."""
    fleet = []
    for v in range(n_vehicles):
        gains = ObserverGains(beta1=(20.0 + v,) * 5)
        fleet.append(tuple(make_observer(kind, params or torpedo(), gains) for kind in KINDS))
    return fleet


@pytest.mark.parametrize("params", [torpedo(), remus100()], ids=["torpedo", "remus100"])
def test_bank_equals_each_observer_run_alone_bit_for_bit(params) -> None:
    n_veh, n_steps = 4, 50
    nu, eta, tau = fleet_signals(n_veh, 3 * n_steps)
    alone = make_fleet(n_veh, params)
    banked = make_fleet(n_veh, params)
    for v in range(n_veh):
        for obs in (*alone[v], *banked[v]):
            obs.reset(eta[0, v], nu[0, v])
    bank = ObserverBank(banked)
    out = np.full((3, n_steps + 1, n_veh, 5), np.nan)
    for block in range(3):
        rows = slice(block * n_steps, (block + 1) * n_steps)
        bank.run(nu[rows], eta[rows], tau, DT, out[:, 1:])  # a strided view, as the simulator
        for v in range(n_veh):
            for o, obs in enumerate(alone[v]):
                expected = obs.run(nu[rows, v], tau[v], DT, eta_seq=eta[rows, v])
                np.testing.assert_array_equal(out[o, 1:, v], expected)
                # the observer object sees the bank's state
                np.testing.assert_array_equal(banked[v][o].tau_d_hat, obs.tau_d_hat)
                for x, y in zip(banked[v][o].state, obs.state, strict=True):
                    np.testing.assert_array_equal(x, y)
    assert np.isnan(out[:, 0]).all()  # row 0 is not written
    assert np.abs(out[:, 1:]).max() > 1.0  # the estimates moved (not a trivial pass)


def test_observers_of_one_vehicle_with_different_nominal_models_keep_their_own_forces() -> None:
    """The bank evaluates the nominal force once per vehicle and nominal model: observers
    of one vehicle that know different models (torpedo, REMUS 100) must each see their own."""
    n_veh, n_steps = 2, 40
    nu, eta, tau = fleet_signals(n_veh, n_steps, seed=8)
    models = (torpedo(), remus100(), torpedo())

    def fleet():
        return [
            tuple(make_observer(k, m) for k, m in zip(KINDS, models, strict=True)),
            tuple(make_observer(k, m) for k, m in zip(KINDS, models[::-1], strict=True)),
        ]

    alone, banked = fleet(), fleet()
    for v in range(n_veh):
        for obs in (*alone[v], *banked[v]):
            obs.reset(eta[0, v], nu[0, v])
    bank = ObserverBank(banked)
    assert bank._force_rows.tolist() == [0, 1, 0, 2, 3, 2]  # shared only within a vehicle
    out = np.empty((3, n_steps, n_veh, 5))
    bank.run(nu, eta, tau, DT, out)
    for v in range(n_veh):
        for o, obs in enumerate(alone[v]):
            expected = obs.run(nu[:, v], tau[v], DT, eta_seq=eta[:, v])
            np.testing.assert_array_equal(out[o, :, v], expected)
    # the model matters: vehicle 0's eso with the torpedo's force would estimate otherwise
    other = make_observer("eso", torpedo())
    other.reset(eta[0, 0], nu[0, 0])
    wrong = other.run(nu[:, 0], tau[0], DT, eta_seq=eta[:, 0])
    assert np.abs(out[1, :, 0] - wrong).max() > 1e-3


def banked_run(n_vehicles: int, n_steps: int):
    """Signals, a fleet of :func:`make_fleet`, its bank and output buffer, after one block
    through the bank."""
    nu, eta, tau = fleet_signals(n_vehicles, n_steps)
    fleet = make_fleet(n_vehicles)
    bank = ObserverBank(fleet)
    out = np.empty((3, n_steps, n_vehicles, 5))
    bank.run(nu, eta, tau, DT, out)
    return nu, eta, tau, fleet, bank, out


def test_reset_and_run_of_a_banked_observer_act_on_the_bank_state() -> None:
    nu, eta, tau, fleet, bank, _ = banked_run(2, 20)
    fleet[1][0].reset(eta[0, 1], nu[0, 1])
    np.testing.assert_array_equal(fleet[1][0].tau_d_hat, 0.0)
    again = np.empty((3, 20, 2, 5))
    bank.run(nu, eta, tau, DT, again)
    fresh = make_fleet(2)[1][0]
    fresh.reset(eta[0, 1], nu[0, 1])
    expected = fresh.run(nu[:, 1], tau[1], DT, eta_seq=eta[:, 1])
    np.testing.assert_array_equal(again[0, :, 1], expected)


def test_non_finite_input_raises_and_changes_no_state() -> None:
    nu, eta, tau, fleet, bank, out = banked_run(3, 10)
    before = [[o.state for o in row] for row in fleet]
    for name in ("nu", "eta", "tau"):
        args = {"nu": nu.copy(), "eta": eta.copy(), "tau": tau.copy()}
        args[name].flat[7] = np.nan
        with pytest.raises(ValueError, match="finite"):
            bank.run(args["nu"], args["eta"], args["tau"], DT, out)
    for row, saved in zip(fleet, before, strict=True):
        for obs, state in zip(row, saved, strict=True):
            for x, y in zip(obs.state, state, strict=True):
                np.testing.assert_array_equal(x, y)


def test_bad_shapes_and_steps_name_the_argument() -> None:
    nu, eta, tau = fleet_signals(2, 10)
    bank = ObserverBank(make_fleet(2))
    out = np.empty((3, 10, 2, 5))
    with pytest.raises(ValueError, match="nu_seq"):
        bank.run(nu[:, :1], eta, tau, DT, out)
    with pytest.raises(ValueError, match="eta_seq"):
        bank.run(nu, eta[:5], tau, DT, out)
    with pytest.raises(ValueError, match="tau"):
        bank.run(nu, eta, tau[:1], DT, out)
    with pytest.raises(ValueError, match="out"):
        bank.run(nu, eta, tau, DT, out[:2])
    with pytest.raises(ValueError, match="dt"):
        bank.run(nu, eta, tau, 0.5, out)


def test_construction_rejects_ragged_fleets_and_shared_observers() -> None:
    fleet = make_fleet(2)
    with pytest.raises(ValueError, match="same number"):
        ObserverBank([fleet[0], fleet[1][:2]])
    with pytest.raises(ValueError, match="twice"):
        ObserverBank([fleet[0], fleet[0]])
    with pytest.raises(ValueError, match=r"observers\[0\]\[1\]"):
        ObserverBank([(fleet[0][0], object())])  # type: ignore[list-item]
    empty = ObserverBank([(), ()])
    zeros = np.zeros((4, 2, 5))
    empty.run(zeros, zeros, np.zeros((2, 5)), DT, np.zeros((0, 4, 2, 5)))


def test_tau_d_hat_view_is_a_read_only_view_of_the_current_estimate() -> None:
    nu, eta, tau = fleet_signals(1, 10)
    obs = make_observer("fteso", torpedo())
    obs.reset(eta[0, 0], nu[0, 0])
    view = obs.tau_d_hat_view
    assert not view.flags.writeable
    obs.run(nu[:, 0], tau[0], DT, eta_seq=eta[:, 0])
    np.testing.assert_array_equal(view, obs.tau_d_hat)  # it follows the state (no copy)
    assert np.abs(view).max() > 0
    ObserverBank([(obs,)])  # the bank moves the state: a new view sees it
    np.testing.assert_array_equal(obs.tau_d_hat_view, obs.tau_d_hat)
