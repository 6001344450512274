"""The simulator's side of navigation: what each vehicle sees when it runs a filter.

With a ``navigation`` section (docs/navigation.md) the closed loop hands every agent, its
observer and its controllers the navigation filter's estimate instead of the true state
(or the truth plus white noise of ``faults.sensors``). Per controller period k:

1. the agents plan from the estimate at t_k (the filter's state after period k-1);
2. the true plant moves over the period;
3. :meth:`NavigationLoop.after_plant` lets the sensors sample the true trajectory and the
   filters process what arrived, with the commanded tau (what each vehicle believes it
   applied); the plant-rate estimates of nu and eta are what the observers read.

The logs get ``eta_hat``, ``nu_hat`` and their standard deviations at the logged samples,
and per period the filter's NEES against the truth (``nav_nees``) and the reported
position bound (``position_bound``); the formation error stays computed from the TRUE
positions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from auvdmpc.navigation import (
    AhrsSettings,
    DepthSettings,
    DvlSettings,
    FilterSettings,
    FixSettings,
    FleetNavigation,
    NavigationSettings,
    SensorSuite,
)
from auvdmpc.vehicle.parameters import VehicleParameters

if TYPE_CHECKING:
    from auvdmpc.config.navigation import NavigationConfig

FloatArray = NDArray[np.float64]

#: Logged arrays indexed by sample: name -> (first component, last component + 1).
SAMPLE_ARRAYS = {
    "eta_hat": (0, 5),
    "nu_hat": (5, 10),
    "eta_hat_std": (0, 5),
    "nu_hat_std": (5, 10),
}
#: Logged arrays indexed by controller period.
PERIOD_ARRAYS = ("nav_nees", "position_bound")


def _timing(block: Any) -> dict[str, Any]:
    return {
        "latency": block.latency,
        "dropout_probability": block.dropout_probability,
        "outages": tuple((float(a), float(b)) for a, b in block.outages),
    }


def navigation_settings(cfg: NavigationConfig) -> NavigationSettings:
    """The :class:`~auvdmpc.navigation.NavigationSettings` of a scenario's section."""
    d, a, z, f = cfg.dvl, cfg.ahrs, cfg.depth, cfg.fix
    suite = SensorSuite(
        dvl=None if d is None else DvlSettings(rate=d.rate, sigma=d.sigma, **_timing(d)),
        ahrs=None
        if a is None
        else AhrsSettings(rate=a.rate, sigma=a.sigma, rate_sigma=a.rate_sigma, **_timing(a)),
        depth=None if z is None else DepthSettings(rate=z.rate, sigma=z.sigma, **_timing(z)),
        fix=None if f is None else FixSettings(rate=f.rate, sigma=f.sigma, **_timing(f)),
    )
    return NavigationSettings(
        sensors=suite,
        filter=FilterSettings(**cfg.filter.model_dump()),
        bound_sigmas=cfg.bound_sigmas,
    )


class NavigationLoop:
    """The navigation of the fleet inside :func:`auvdmpc.sim.closed_loop.run_closed_loop`.

    Parameters
    ----------
    navigation
        Sensors and filters of the fleet.
    n_sub
        Plant steps per controller period.
    """

    def __init__(self, navigation: FleetNavigation, n_sub: int) -> None:
        self.navigation = navigation
        n = navigation.n_auv
        self._obs_nu = np.zeros((n_sub, n, 5))
        self._obs_eta = np.zeros((n_sub, n, 5))
        self._est = np.zeros((n_sub + 1, n, 10))
        self._std = np.zeros((n_sub + 1, n, 10))

    def log_spec(
        self, rows: int, periods: int, n: int
    ) -> dict[str, tuple[tuple[int, ...], Any, float]]:
        """Shapes, dtypes and fill values of the arrays this adds to the logs."""
        spec: dict[str, tuple[tuple[int, ...], Any, float]] = {
            name: ((rows, n, 5), np.float64, np.nan) for name in SAMPLE_ARRAYS
        }
        spec.update({name: ((periods, n), np.float64, np.nan) for name in PERIOD_ARRAYS})
        return spec

    def start(self, eta: FloatArray, nu: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Start the filters at t = 0; the estimate (eta_hat, nu_hat) the agents start from."""
        self.navigation.start(eta, nu)
        return self.measure()

    def measure(self) -> tuple[FloatArray, FloatArray]:
        """What the vehicles believe now: copies of (eta_hat, nu_hat), (N, 5) each."""
        return self.navigation.eta_hat.copy(), self.navigation.nu_hat.copy()

    def position_bound(self) -> FloatArray:
        """The position bound each vehicle reports [m], (N,)."""
        return self.navigation.position_bound()

    def after_plant(
        self, k: int, tau: FloatArray, traj_eta: FloatArray, traj_nu: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Filter period k; the plant-rate (nu_hat, eta_hat) the observers read, (n_sub, N, 5).

        Raises
        ------
        ValueError
            For a non-finite trajectory or tau (the caller stops the run).
        """
        n_sub = traj_eta.shape[0] - 1
        est, std = self.navigation.advance(k * n_sub, tau, traj_eta, traj_nu)
        self._est, self._std = est, std
        self._obs_nu[:] = est[:-1, :, 5:]
        self._obs_eta[:] = est[:-1, :, :5]
        return self._obs_nu, self._obs_eta

    def log_samples(
        self, arrays: dict[str, NDArray[Any]], r0: int, r1: int, first: int, every: int
    ) -> None:
        """Log the period's plant steps ``first::every`` into sample rows r0:r1."""
        rows = slice(first, self._est.shape[0] - 1, every)
        for name, (a, b) in SAMPLE_ARRAYS.items():
            src = self._std if name.endswith("_std") else self._est
            arrays[name][r0:r1] = src[rows, :, a:b]

    def log_period(self, arrays: dict[str, NDArray[Any]], kb: int) -> None:
        """Log the NEES against the true state at the period's end, and the bound."""
        arrays["nav_nees"][kb] = self.navigation.nees()
        arrays["position_bound"][kb] = self.navigation.position_bound()


def navigation_loop(
    cfg: NavigationConfig,
    nominal: VehicleParameters,
    n_auv: int,
    plant_step: float,
    n_sub: int,
    n_steps: int,
    rng: np.random.Generator,
) -> NavigationLoop | None:
    """The navigation of a run (None when the section is off: nothing is drawn)."""
    if not cfg.enabled:
        return None
    fleet = FleetNavigation(
        navigation_settings(cfg), nominal, n_auv, plant_step, n_steps, rng, period_steps=n_sub
    )
    return NavigationLoop(fleet, n_sub)


__all__ = [
    "PERIOD_ARRAYS",
    "SAMPLE_ARRAYS",
    "NavigationLoop",
    "navigation_loop",
    "navigation_settings",
]
