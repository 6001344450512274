"""Every observer of a fleet advanced over one controller period in one compiled call.

A closed-loop run calls three observers (the active one and two shadows, docs/decisions.md
"Observers") of every vehicle once per period. Each call of :meth:`DisturbanceObserver.run`
costs about as much in argument checking and numba dispatch as its 50 plant steps of
arithmetic (BENCHMARKS.md), so the simulator runs them through an :class:`ObserverBank`:
the same block kernels of eqs. (7), (67), (68), called from one compiled loop. The inputs
are checked finite once for the fleet, and the nominal force ``C* nu + D* nu + g*`` the
kernels need at every step is evaluated once per vehicle and nominal model, not once per
observer (a vehicle's three observers share it; bit for bit what each would compute).

Each observer still reads only its own vehicle's measurements and keeps its own state:
the bank moves the observers' states into one array and leaves every observer a view of
its row, so ``tau_d_hat``, ``state`` and ``reset`` of the observer objects see what the
bank computes (and :meth:`DisturbanceObserver.run` still works on them).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import NDArray

from auvdmpc.observers.base import (
    DisturbanceObserver,
    FloatArray,
    nominal_force_seq,
    validate_step,
)
from auvdmpc.observers.eso import LinearESO, linear_eso_block
from auvdmpc.observers.fteso import FTESO, fteso_block
from auvdmpc.observers.fteso68 import FTESO68, fteso68_block

IntArray = NDArray[np.int64]

#: Kernel selector of :func:`_run_bank` per observer class.
_KIND_CODES: dict[type[DisturbanceObserver], int] = {FTESO: 0, LinearESO: 1, FTESO68: 2}


@njit(cache=True)
def _run_bank(
    kinds: IntArray,
    slots: IntArray,
    force_rows: IntArray,
    packed: FloatArray,
    forms: IntArray,
    gains: FloatArray,
    exponents: FloatArray,
    states: FloatArray,
    nu_seq: FloatArray,
    eta_seq: FloatArray,
    tau: FloatArray,
    dt: float,
    forces: FloatArray,
    out: FloatArray,
) -> bool:
    """Advance observer j (vehicle ``slots[j, 0]``, slot ``slots[j, 1]``) over the block.

    Observer j reads the nominal force sequence ``forces[force_rows[j]]`` (rows numbered
    in order of first use; ``forces`` is the bank's buffer, (rows, n, 5)). Every force
    sequence, and with it every vehicle's input, is computed and checked finite before any
    observer moves, so a False return leaves every state unchanged.
    """
    done = 0
    for j in range(kinds.shape[0]):
        f = force_rows[j]
        if f == done:
            v = slots[j, 0]
            if not nominal_force_seq(packed[j], nu_seq[:, v], eta_seq[:, v], tau[v], forces[f]):
                return False
            done += 1
    for j in range(kinds.shape[0]):
        v = slots[j, 0]
        o = slots[j, 1]
        f = force_rows[j]
        nu_v = nu_seq[:, v]
        p, form, g, e, x = packed[j], forms[j], gains[j], exponents[j], states[j]
        est = out[o, :, v]
        if kinds[j] == 0:
            fteso_block(p, form, g, e, x, nu_v, forces[f], tau[v], dt, est)
        elif kinds[j] == 1:
            linear_eso_block(p, form, g, e, x, nu_v, forces[f], tau[v], dt, est)
        else:
            fteso68_block(p, form, g, e, x, nu_v, forces[f], tau[v], dt, est)
    return True


class ObserverBank:
    """The observers of N vehicles, run together (see the module docstring).

    Parameters
    ----------
    observers
        Per vehicle, its observers in a fixed order (every vehicle the same number, each
        an :class:`~auvdmpc.observers.FTESO`, :class:`~auvdmpc.observers.LinearESO` or
        :class:`~auvdmpc.observers.FTESO68`). Their states move into the bank; an
        observer belongs to one bank at a time (the newest).

    Raises
    ------
    ValueError
        For vehicles with different numbers of observers, an observer of another class,
        or one listed twice.
    """

    def __init__(self, observers: Sequence[Sequence[DisturbanceObserver]]) -> None:
        per_vehicle = [tuple(v) for v in observers]
        self.n_vehicles = len(per_vehicle)
        counts = {len(v) for v in per_vehicle}
        if len(counts) > 1:
            raise ValueError(
                "observers: expected the same number of observers per vehicle, "
                f"got {sorted(counts)}"
            )
        self.n_observers = counts.pop() if counts else 0
        flat = [(v, o, obs) for v, row in enumerate(per_vehicle) for o, obs in enumerate(row)]
        if len({id(obs) for _, _, obs in flat}) != len(flat):
            raise ValueError("observers: an observer is listed twice")
        for v, o, obs in flat:
            if type(obs) not in _KIND_CODES:
                raise ValueError(
                    f"observers[{v}][{o}]: expected FTESO, LinearESO or FTESO68, "
                    f"got {type(obs).__name__}"
                )
        self._observers = tuple(obs for _, _, obs in flat)
        self._kinds = np.array([_KIND_CODES[type(obs)] for obs in self._observers], dtype=np.int64)
        self._slots = np.array([(v, o) for v, o, _ in flat], dtype=np.int64).reshape(-1, 2)
        self._packed = np.ascontiguousarray(
            np.stack([obs._packed for obs in self._observers]) if flat else np.zeros((0, 1))
        )
        self._forms = np.array([obs._form for obs in self._observers], dtype=np.int64)
        # One nominal force sequence per vehicle and distinct nominal parameter vector,
        # numbered in order of first use (what _run_bank relies on).
        row_of: dict[tuple[int, bytes], int] = {}
        self._force_rows = np.array(
            [row_of.setdefault((v, obs._packed.tobytes()), len(row_of)) for v, _, obs in flat],
            dtype=np.int64,
        )
        self._forces = np.empty((len(row_of), 0, 5))
        self._gains = np.ascontiguousarray(
            np.stack([obs._gain_matrix for obs in self._observers]) if flat else np.zeros((0, 3, 5))
        )
        self._exponents = np.ascontiguousarray(
            np.stack([obs._exponents for obs in self._observers]) if flat else np.zeros((0, 3))
        )
        self._states = np.zeros((len(flat), 4, 5))
        for j, obs in enumerate(self._observers):
            self._states[j] = obs._state
            obs._state = self._states[j]
        self._valid_step = float("nan")

    def run(
        self, nu_seq: FloatArray, eta_seq: FloatArray, tau: FloatArray, dt: float, out: FloatArray
    ) -> None:
        """Advance every observer over ``n`` plant steps with each vehicle's tau held.

        Parameters
        ----------
        nu_seq, eta_seq : ndarray, shape (n, N, 5)
            Measured body velocities and poses at the start of each plant step.
        tau : ndarray, shape (N, 5)
            The force each vehicle believes it applied over the block.
        dt : float
            Plant step [s] (:func:`~auvdmpc.observers.base.validate_step`).
        out : ndarray, shape (n_observers, n, N, 5)
            ``out[o, k, v]`` receives vehicle v's observer o estimate after step k (may be
            a view, e.g. rows 1.. of a larger log buffer).

        Raises
        ------
        ValueError
            For arrays of the wrong shape or with non-finite values (no state changes), or
            an invalid ``dt``.
        """
        n = nu_seq.shape[0] if nu_seq.ndim == 3 else -1
        shape = (n, self.n_vehicles, 5)
        for name, arr in (("nu_seq", nu_seq), ("eta_seq", eta_seq)):
            if arr.dtype != np.float64 or arr.shape != shape or n < 1:
                raise ValueError(
                    f"{name}: expected a float64 array (n, {self.n_vehicles}, 5), "
                    f"got {arr.dtype} {arr.shape}"
                )
        if tau.dtype != np.float64 or tau.shape != (self.n_vehicles, 5):
            raise ValueError(f"tau: expected shape ({self.n_vehicles}, 5), got {tau.shape}")
        if out.dtype != np.float64 or out.shape != (self.n_observers, *shape):
            raise ValueError(
                f"out: expected a float64 array {(self.n_observers, *shape)}, got {out.shape}"
            )
        if dt != self._valid_step:
            self._valid_step = validate_step(dt)
        if not self._observers:
            return
        if self._forces.shape[1] != n:  # the block length is the same every period
            self._forces = np.empty((self._forces.shape[0], n, 5))
        finite = _run_bank(
            self._kinds, self._slots, self._force_rows, self._packed, self._forms, self._gains,
            self._exponents, self._states, nu_seq, eta_seq, tau, self._valid_step, self._forces,
            out,
        )  # fmt: skip
        if not finite:
            raise ValueError("nu_seq, eta_seq, tau: every value must be finite")


__all__ = ["ObserverBank"]
