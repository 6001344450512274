"""The vehicles' world: the external disturbance of eq. (65), ocean currents, sensor noise.

docs/decisions.md "Vehicle": tau_c is eq. (65) exactly; the optional extras are a constant
or first-order Gauss-Markov ocean current in the earth frame, which enters the plant
through the relative velocity (see :mod:`auvdmpc.sim.plant`), and sensor noise. Each can be
switched off: :class:`NoDisturbance` (or gain 0), no current (``None``), and
:class:`SensorNoise` with zero sigmas.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Eq. (65): tau_c = SIGN_AMPLITUDE * sign(nu) + SINE_AMPLITUDE * sin(SINE_FREQUENCY * t),
#: per DOF (u, v, w, q, r), in N and N m (frequencies in rad/s).
SIGN_AMPLITUDE = np.array([0.1, 0.1, 0.08, 0.02, 0.05])
SINE_AMPLITUDE = np.array([0.2, 0.3, 0.2, 0.1, 0.1])
SINE_FREQUENCY = np.array([0.1, 0.3, 0.5, 0.3, 0.3])


@njit(cache=True)
def paper_tau_c_into(t: float, nu: FloatArray, gain: float, out: FloatArray) -> None:
    """Write ``gain`` times eq. (65) at time t and body velocity nu into ``out`` (5,).

    ``sign(0) = 0`` as in the paper's notation section. Allocation-free, for compiled loops.
    """
    for i in range(5):
        s = 0.0
        if nu[i] > 0.0:
            s = 1.0
        elif nu[i] < 0.0:
            s = -1.0
        out[i] = gain * (SIGN_AMPLITUDE[i] * s + SINE_AMPLITUDE[i] * np.sin(SINE_FREQUENCY[i] * t))


@njit(cache=True)
def paper_tau_c(t: float, nu: FloatArray, gain: float) -> FloatArray:
    """``gain`` times the external disturbance tau_c of eq. (65), shape (5,) [N, N m]."""
    out = np.empty(5)
    paper_tau_c_into(t, nu, gain, out)
    return out


def _check_gain(gain: float) -> float:
    val = float(gain)
    if not math.isfinite(val) or val < 0:
        raise ValueError(f"disturbance.paper_gain: expected a finite value >= 0, got {gain!r}")
    return val


class PaperDisturbance:
    """External disturbance tau_c of eq. (65), scaled by ``gain`` (0 switches it off).

    Parameters
    ----------
    gain : float
        Multiplies eq. (65); 1 is the paper, >= 0.
    """

    def __init__(self, gain: float = 1.0) -> None:
        self._gain = _check_gain(gain)

    @property
    def gain(self) -> float:
        """The factor on eq. (65) (what the compiled plant reads)."""
        return self._gain

    def evaluate(self, t: float, nu: ArrayLike) -> FloatArray:
        """tau_c at time t for body velocities nu of shape (5,) or (N, 5); same shape out."""
        arr = np.asarray(nu, dtype=float)
        if arr.shape[-1:] != (5,) or arr.ndim > 2:
            raise ValueError(f"nu: expected shape (5,) or (N, 5), got {arr.shape}")
        return self._gain * (
            SIGN_AMPLITUDE * np.sign(arr) + SINE_AMPLITUDE * np.sin(SINE_FREQUENCY * float(t))
        )

    def __repr__(self) -> str:
        return f"{type(self).__name__}(gain={self._gain:g})"


class NoDisturbance(PaperDisturbance):
    """No external disturbance: tau_c = 0 (eq. (65) with gain 0)."""

    def __init__(self) -> None:
        super().__init__(0.0)

    def __repr__(self) -> str:
        return "NoDisturbance()"


def _vec3(name: str, value: object) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    if arr.shape == ():
        arr = np.full(3, float(arr))
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected 3 finite values (north, east, down), got {value!r}")
    return arr


class ConstantCurrent:
    """A uniform, constant, irrotational ocean current v_c^n in the earth (NED) frame.

    Parameters
    ----------
    velocity : array_like, shape (3,)
        [north, east, down] current velocity [m/s].
    """

    def __init__(self, velocity: ArrayLike) -> None:
        self._velocity = _vec3("disturbance.current.velocity", velocity)
        self._velocity.setflags(write=False)

    @property
    def velocity(self) -> FloatArray:
        """The current velocity [m/s] (read-only)."""
        return self._velocity

    def sample(self, times: ArrayLike) -> FloatArray:
        """The current at ``times``, shape (len(times), 3) [m/s], earth frame."""
        arr = np.asarray(times, dtype=float)
        if arr.ndim != 1 or not np.all(np.isfinite(arr)):
            raise ValueError(f"times: expected a 1-D array of finite times, got shape {arr.shape}")
        return np.tile(self._velocity, (arr.shape[0], 1))

    def __repr__(self) -> str:
        return f"ConstantCurrent(velocity={self._velocity.tolist()})"


@njit(cache=True)
def _gauss_markov_path(
    mean: FloatArray, decay: FloatArray, scale: FloatArray, noise: FloatArray
) -> FloatArray:
    """Exact recursion x_{k+1} = m + decay (x_k - m) + scale w_{k+1}, with x_0 = noise[0]."""
    n = noise.shape[0]
    out = np.empty((n, 3))
    for a in range(3):
        out[0, a] = noise[0, a]
    for k in range(n - 1):
        for a in range(3):
            out[k + 1, a] = mean[a] + decay[a] * (out[k, a] - mean[a]) + scale[a] * noise[k + 1, a]
    return out


class GaussMarkovCurrent:
    """First-order Gauss-Markov ocean current per earth axis (Fossen 2021, Ch. 10, currents).

    Each axis is an Ornstein-Uhlenbeck process ``dx = -(x - m)/T dt + sigma sqrt(2/T) dW``
    with stationary mean m, standard deviation sigma and autocorrelation
    ``sigma^2 exp(-|tau| / T)``. One realisation is defined on the grid ``t_k = k step``
    (k >= 0) by the exact discretisation
    ``x_{k+1} = m + e^{-step/T} (x_k - m) + sigma sqrt(1 - e^{-2 step/T}) w_k``,
    ``w_k ~ N(0, 1)`` from a numpy Generator seeded with ``seed``, starting from the
    stationary distribution at t = 0; between grid times it is interpolated linearly (as
    the plant does between its steps).

    :meth:`sample` is therefore a pure function of (seed, step, times): the same t gives the
    same current however the run is chunked (one call for the whole run, or one per
    controller period).

    Parameters
    ----------
    mean : array_like, shape (3,)
        Mean current [north, east, down] [m/s].
    sigma : float or array_like, shape (3,)
        Stationary standard deviation per axis [m/s], >= 0.
    time_constant : float or array_like, shape (3,)
        Correlation time T per axis [s], > 0.
    seed : int
        Seed of the numpy Generator, >= 0.
    step : float
        Grid step [s], > 0; use the plant step so the plant sees the exact grid values.
    """

    def __init__(
        self,
        mean: ArrayLike,
        sigma: ArrayLike,
        time_constant: ArrayLike,
        seed: int,
        step: float = 0.01,
    ) -> None:
        self._mean = _vec3("disturbance.current.velocity", mean)
        self._sigma = _vec3("disturbance.current.sigma", sigma)
        if np.any(self._sigma < 0):
            raise ValueError(
                f"disturbance.current.sigma: expected values >= 0, got {self._sigma.tolist()}"
            )
        self._time_constant = _vec3("disturbance.current.time_constant", time_constant)
        if np.any(self._time_constant <= 0):
            raise ValueError(
                "disturbance.current.time_constant: expected values > 0, got "
                f"{self._time_constant.tolist()}"
            )
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
        step_val = float(step)
        if not math.isfinite(step_val) or step_val <= 0:
            raise ValueError(f"step: expected a finite value > 0, got {step!r}")
        self._seed = int(seed)
        self._step = step_val
        self._decay = np.exp(-step_val / self._time_constant)
        self._scale = self._sigma * np.sqrt(-np.expm1(-2.0 * step_val / self._time_constant))
        self._path = np.empty((0, 3))

    @property
    def mean(self) -> FloatArray:
        """Stationary mean [m/s] (copy)."""
        return self._mean.copy()

    @property
    def sigma(self) -> FloatArray:
        """Stationary standard deviation per axis [m/s] (copy)."""
        return self._sigma.copy()

    @property
    def time_constant(self) -> FloatArray:
        """Correlation time per axis [s] (copy)."""
        return self._time_constant.copy()

    @property
    def step(self) -> float:
        """Grid step of the realisation [s]."""
        return self._step

    def _ensure_grid(self, n_grid: int) -> None:
        """Make the cached realisation cover grid indices 0..n_grid-1.

        The path is regenerated from the seed at (at least) twice the length: the noise is
        drawn in time order, so a longer draw starts with the shorter one and cached values
        never change.
        """
        if self._path.shape[0] >= n_grid:
            return
        n = max(n_grid, 2 * self._path.shape[0], 1024)
        noise = np.random.default_rng(self._seed).standard_normal((n, 3))
        noise[0] = self._mean + self._sigma * noise[0]
        self._path = _gauss_markov_path(self._mean, self._decay, self._scale, noise)

    def sample(self, times: ArrayLike) -> FloatArray:
        """The realisation at ``times`` >= 0 (any order), shape (len(times), 3) [m/s]."""
        arr = np.asarray(times, dtype=float)
        if arr.ndim != 1 or arr.shape[0] < 1:
            raise ValueError(f"times: expected a non-empty 1-D array, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise ValueError("times: expected finite times >= 0 (the realisation starts at 0)")
        pos = arr / self._step
        idx = np.floor(pos).astype(np.int64)
        frac = (pos - idx)[:, None]
        self._ensure_grid(int(idx.max()) + 2)
        return self._path[idx] * (1.0 - frac) + self._path[idx + 1] * frac

    def __repr__(self) -> str:
        return (
            f"GaussMarkovCurrent(mean={self._mean.tolist()}, sigma={self._sigma.tolist()}, "
            f"time_constant={self._time_constant.tolist()}, seed={self._seed}, "
            f"step={self._step:g})"
        )


OceanCurrent = ConstantCurrent | GaussMarkovCurrent


def make_current(
    kind: str,
    velocity: ArrayLike = (0.0, 0.0, 0.0),
    sigma: ArrayLike = 0.0,
    time_constant: ArrayLike = 60.0,
    seed: int = 0,
    step: float = 0.01,
) -> OceanCurrent | None:
    """Build the ocean current named in a scenario (``disturbance.current``).

    Parameters
    ----------
    kind : {'none', 'constant', 'gauss_markov'}
        ``'none'`` returns None (no current).
    velocity : array_like, shape (3,)
        Constant current, or the Gauss-Markov mean [m/s], earth frame.
    sigma, time_constant : float or array_like, shape (3,)
        Gauss-Markov standard deviation [m/s] and correlation time [s].
    seed : int
        Gauss-Markov seed.
    step : float
        Gauss-Markov grid step [s] (the plant step).
    """
    if kind == "none":
        return None
    if kind == "constant":
        return ConstantCurrent(velocity)
    if kind == "gauss_markov":
        return GaussMarkovCurrent(velocity, sigma, time_constant, seed, step)
    raise ValueError(
        f"disturbance.current.kind: unknown kind {kind!r}; "
        "expected 'none', 'constant' or 'gauss_markov'"
    )


class SensorNoise:
    """Additive white Gaussian measurement noise on the pose and velocity (e.g. USBL).

    Parameters
    ----------
    position_sigma : float
        Standard deviation on x, y, z [m], >= 0.
    attitude_sigma : float
        Standard deviation on theta, psi [rad], >= 0.
    velocity_sigma : float
        Standard deviation on every component of nu [m/s, rad/s], >= 0.
    seed : int
        Seed of the internal numpy Generator; successive :meth:`apply` calls draw
        successive noise, so a seed fixes the whole sequence.

    Notes
    -----
    With every sigma zero the noise is off: :meth:`apply` returns exact copies and draws
    nothing.
    """

    def __init__(
        self,
        position_sigma: float = 0.0,
        attitude_sigma: float = 0.0,
        velocity_sigma: float = 0.0,
        seed: int = 0,
    ) -> None:
        sig = {}
        for name, value in (
            ("position_sigma", position_sigma),
            ("attitude_sigma", attitude_sigma),
            ("velocity_sigma", velocity_sigma),
        ):
            val = float(value)
            if not math.isfinite(val) or val < 0:
                raise ValueError(
                    f"disturbance.sensor_noise.{name}: expected a finite value >= 0, got {value!r}"
                )
            sig[name] = val
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
        self._eta_sigma = np.array([sig["position_sigma"]] * 3 + [sig["attitude_sigma"]] * 2)
        self._nu_sigma = np.full(5, sig["velocity_sigma"])
        self._rng = np.random.default_rng(int(seed))

    @property
    def enabled(self) -> bool:
        """Whether any sigma is nonzero."""
        return bool(np.any(self._eta_sigma > 0) or np.any(self._nu_sigma > 0))

    def apply(self, eta: ArrayLike, nu: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Noisy copies of ``eta`` and ``nu`` (shape (5,) or (N, 5)); inputs are not changed."""
        eta_arr = np.array(eta, dtype=float)
        nu_arr = np.array(nu, dtype=float)
        if eta_arr.shape[-1:] != (5,) or eta_arr.ndim > 2 or nu_arr.shape != eta_arr.shape:
            raise ValueError(
                "eta, nu: expected equal shapes (5,) or (N, 5), got "
                f"{eta_arr.shape} and {nu_arr.shape}"
            )
        if not self.enabled:
            return eta_arr, nu_arr
        eta_arr += self._eta_sigma * self._rng.standard_normal(eta_arr.shape)
        nu_arr += self._nu_sigma * self._rng.standard_normal(nu_arr.shape)
        return eta_arr, nu_arr

    def __repr__(self) -> str:
        return (
            f"SensorNoise(position_sigma={self._eta_sigma[0]:g}, "
            f"attitude_sigma={self._eta_sigma[3]:g}, velocity_sigma={self._nu_sigma[0]:g})"
        )
