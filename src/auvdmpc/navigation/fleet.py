"""The navigation of a whole fleet over one run: sensors, filters and position bounds.

What the simulator calls once per controller period (docs/navigation.md): after the true
plant has moved over the period, :meth:`FleetNavigation.advance` lets every vehicle's
sensors sample the true trajectory and its filter process what arrived; the estimate at
the end of the period is what the vehicle's controllers see at the next one, and the
plant-rate estimates are what its disturbance observers read. Nothing here knows the
scenario or the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from auvdmpc.navigation.filter import (
    N_NAV,
    FilterSettings,
    FloatArray,
    NavigationFilter,
    initial_estimate,
)
from auvdmpc.navigation.sensors import SensorSuite, sample_step, schedule
from auvdmpc.vehicle.parameters import VehicleParameters

#: sqrt of the 95 % quantile of chi-square with 3 degrees of freedom: a sphere of this many
#: standard deviations holds the true position with probability 0.95 (isotropic errors).
BOUND_SIGMAS_95 = 2.7955


@dataclass(frozen=True)
class NavigationSettings:
    """Sensors, filter and the position bound a vehicle reports (docs/navigation.md).

    Attributes
    ----------
    sensors
        The sensor suite of every AUV.
    filter
        Process noise and prior of every AUV's filter.
    bound_sigmas
        k of the reported position bound ``k sqrt(trace P_pos)`` [m], >= 0 (0: report 0).
        sqrt(trace) is at least the largest standard deviation along any direction, so
        the sphere holds at least the probability of the isotropic case.
    """

    sensors: SensorSuite = field(default_factory=SensorSuite)
    filter: FilterSettings = field(default_factory=FilterSettings)
    bound_sigmas: float = BOUND_SIGMAS_95

    def __post_init__(self) -> None:
        if not (math.isfinite(self.bound_sigmas) and self.bound_sigmas >= 0):
            raise ValueError(
                f"navigation.bound_sigmas: expected a finite value >= 0, got {self.bound_sigmas!r}"
            )


class FleetNavigation:
    """Sensors and navigation filters of N vehicles over ``n_steps`` plant steps.

    Parameters
    ----------
    settings
        Sensors, filter, bound.
    nominal
        Nominal model M*, C*, D*, g* (one set shared, or one per vehicle).
    n_auv, dt, n_steps
        Fleet size, plant step [s] and length of the run in plant steps.
    rng
        The Generator of every sensor draw and of the prior mean (seeded by the caller).
    period_steps
        Plant steps per controller period: the covariance moves every
        ``gcd(period_steps, sample_step(sensors))`` steps, which keeps it current at every
        sample and at every period's end (docs/decisions.md "Navigation consistency and
        speed").
    """

    def __init__(
        self,
        settings: NavigationSettings,
        nominal: VehicleParameters | Sequence[VehicleParameters],
        n_auv: int,
        dt: float,
        n_steps: int,
        rng: np.random.Generator,
        period_steps: int = 1,
    ) -> None:
        self.settings = settings
        self.n_auv = n_auv
        self.schedule = schedule(settings.sensors, n_auv, n_steps, dt, rng)
        every = math.gcd(int(period_steps), sample_step(settings.sensors, dt))
        self.filter = NavigationFilter(nominal, n_auv, dt, settings.filter, every)
        self._rng = rng
        self._est = np.zeros((1, n_auv, N_NAV))
        self._std = np.zeros((1, n_auv, N_NAV))
        self._bound = np.zeros(n_auv)

    def start(self, eta: FloatArray, nu: FloatArray) -> None:
        """Start every filter from a prior drawn around the true (eta, nu) at t = 0."""
        eta0, nu0 = initial_estimate(eta, nu, self.settings.filter, self._rng)
        self.filter.reset(eta0, nu0, self.schedule)
        self._est = np.zeros((1, self.n_auv, N_NAV))
        self._est[0, :, :5] = eta0
        self._est[0, :, 5:] = nu0
        self._std = np.zeros((1, self.n_auv, N_NAV))
        self._std[0] = np.sqrt(np.diagonal(self.filter.P[:, :N_NAV, :N_NAV], axis1=1, axis2=2))

    @property
    def eta_hat(self) -> FloatArray:
        """The latest estimate of eta, (N, 5) (a view: copy to keep)."""
        return self._est[-1, :, :5]

    @property
    def nu_hat(self) -> FloatArray:
        """The latest estimate of nu, (N, 5) (a view: copy to keep)."""
        return self._est[-1, :, 5:]

    def position_bound(self) -> FloatArray:
        """``bound_sigmas * sqrt(trace P_pos)`` of every vehicle [m], (N,) (a reused buffer)."""
        np.multiply(self.settings.bound_sigmas, self.filter.position_std, out=self._bound)
        return self._bound

    def nees(self) -> FloatArray:
        """NEES of every vehicle's [eta, nu] estimate against the truth at the end of the
        last period, (N,) (nan before the first; a view)."""
        return self.filter.nees

    def advance(
        self, step0: int, tau: FloatArray, traj_eta: FloatArray, traj_nu: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Sample and filter plant steps step0+1 .. step0+n_sub with the commanded tau held.

        ``traj_eta``, ``traj_nu`` (n_sub + 1, N, 5): the true state at steps
        step0..step0+n_sub. Returns the estimates of [eta, nu] and their standard
        deviations at those steps, (n_sub + 1, N, 10) each (buffers reused by the next
        call); row 0 is the estimate the period started from.

        Raises
        ------
        ValueError
            For non-finite input (the filters are left unchanged).
        """
        rows = traj_eta.shape[0]
        if self._est.shape[0] != rows:  # row 0 is written from the filter's state
            self._est = np.zeros((rows, self.n_auv, N_NAV))
            self._std = np.zeros((rows, self.n_auv, N_NAV))
        self.filter.run(self.schedule, step0, tau, traj_eta, traj_nu, self._est, self._std)
        return self._est, self._std


__all__ = ["BOUND_SIGMAS_95", "FleetNavigation", "NavigationSettings"]
