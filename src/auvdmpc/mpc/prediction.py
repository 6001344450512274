"""Condensed prediction models of the controllers, eqs. (21)-(23), (37), (48)-(49).

Every model is written as ``Y = Phi x(k) + Gamma z + offset`` where ``Y`` stacks the
outputs ``y(k+1|k) .. y(k+Np|k)`` (row block ``l-1`` is ``y(k+l|k)``) and ``z`` is the
decision vector of the QP. ``z`` enters through an :class:`IncrementBasis`, which maps it
to the stacked input increments ``[du(k); ...; du(k+Np-1)]``:

* move blocking, eq. (22): ``z`` holds ``du(k) .. du(k+Nc-1)`` and the increments are
  zero after ``Nc`` (``Gamma`` is the ``H_iu`` of (23) and (37));
* Laguerre, eq. (47): ``z = bar K`` and ``du(k+l) = bar L(l)^T bar K`` over the whole
  prediction horizon (docs/decisions.md "Laguerre"), so ``Gamma`` is the ``mu(l)^T`` of (49).

Each basis column drives exactly one input, so ``du(k+j)[p(c)] += values[j, c] z[c]``;
the compiled kernels use that to form ``Gamma`` in ``O(Np n_z n_y)`` (outer loop) and
``O(Np^2 n_z n_y)`` (constant ``A``) operations instead of multiplying dense matrices.

Structure used (the matrices are rebuilt every control period):

* outer loop (19): ``eta(k+1) = eta(k) + Ts J_l v(k)``, ``v(k) = v(k-1) + du(k)``, a pure
  integrator chain: with ``P_l = Ts sum_{m<l} J_m`` the block of ``du(k+j)`` in
  ``y(k+l)`` is ``P_l - P_j`` (cumulative sums, :func:`integrator_chain_prediction`);
* inner loop (35): constant ``A``; the powers ``C A^m`` are formed once per period and
  ``Gamma`` is block Toeplitz (:func:`lti_prediction`);
* single loop: the inner-loop velocity model feeding the kinematic integrator chain
  (:func:`single_loop_prediction`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvdmpc.mpc.laguerre import laguerre_block_basis

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BasisKind = Literal["blocking", "laguerre"]


ArrayT = TypeVar("ArrayT", bound=NDArray[Any])


def _readonly(arr: ArrayT) -> ArrayT:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class IncrementBasis:
    """Map from the QP decision vector to the input increments over the horizon.

    ``du(k+j)[input_of_column[c]] += values[j, c] * z[c]`` for ``j = 0 .. horizon-1``.
    Build it with :func:`move_blocking_basis` or :func:`laguerre_increment_basis`.
    """

    kind: BasisKind
    """``'blocking'`` (standard increments over Nc, eq. 22) or ``'laguerre'`` (eq. 47)."""
    n_inputs: int
    """Number of inputs n_u."""
    values: FloatArray
    """Coefficient of column c in the increment at time j, shape (horizon, n_z)."""
    input_of_column: IntArray
    """Input driven by each column, shape (n_z,)."""
    matrix: FloatArray = field(init=False)
    """Dense map, shape (horizon * n_u, n_z): stacked increments = matrix @ z."""
    cumulative: FloatArray = field(init=False)
    """Dense map of the accumulated increments, row block j = sum_{i<=j} du(k+i)."""

    def __post_init__(self) -> None:
        values = np.ascontiguousarray(self.values, dtype=float)
        columns = np.ascontiguousarray(self.input_of_column, dtype=np.int64)
        if values.ndim != 2 or columns.shape != (values.shape[1],):
            raise ValueError(
                f"values, input_of_column: expected shapes (horizon, n_z) and (n_z,), got "
                f"{values.shape} and {columns.shape}"
            )
        if np.any(columns < 0) or np.any(columns >= self.n_inputs):
            raise ValueError(
                f"input_of_column: expected inputs in [0, {self.n_inputs - 1}], got {columns}"
            )
        horizon, n_z = values.shape
        dense = np.zeros((horizon, self.n_inputs, n_z))
        dense[:, columns, np.arange(n_z)] = values
        object.__setattr__(self, "values", _readonly(values))
        object.__setattr__(self, "input_of_column", _readonly(columns))
        object.__setattr__(self, "matrix", _readonly(dense.reshape(horizon * self.n_inputs, n_z)))
        cumulative = np.cumsum(dense, axis=0).reshape(horizon * self.n_inputs, n_z)
        object.__setattr__(self, "cumulative", _readonly(cumulative))

    @property
    def horizon(self) -> int:
        """Number of increment samples covered (Np)."""
        return int(self.values.shape[0])

    @property
    def n_parameters(self) -> int:
        """Number of decision variables n_z (5 Nc, or sum M_p for Laguerre)."""
        return int(self.values.shape[1])

    def increments(self, z: FloatArray) -> FloatArray:
        """Return the increments ``du(k+j)``, shape (horizon, n_u), for decision ``z``."""
        return (self.matrix @ z).reshape(self.horizon, self.n_inputs)


def move_blocking_basis(n_inputs: int, Np: int, Nc: int) -> IncrementBasis:
    """Standard increments ``du(k) .. du(k+Nc-1)`` (eq. 22), zero from ``k+Nc`` on.

    Column ``c`` is ``du(k + c // n_u)[c % n_u]``.

    Raises
    ------
    ValueError
        If ``n_inputs < 1`` or not ``1 <= Nc <= Np``.
    """
    if n_inputs < 1:
        raise ValueError(f"n_inputs: expected >= 1, got {n_inputs}")
    if not 1 <= Nc <= Np:
        raise ValueError(f"Nc: expected 1 <= Nc <= Np = {Np}, got {Nc}")
    n_z = n_inputs * Nc
    values = np.zeros((Np, n_z))
    columns = np.arange(n_z)
    values[columns // n_inputs, columns] = 1.0
    return IncrementBasis("blocking", n_inputs, values, columns % n_inputs)


def laguerre_increment_basis(a: ArrayLike, M: ArrayLike, Np: int) -> IncrementBasis:
    """Laguerre increments over the whole horizon, eq. (47) (docs/decisions.md "Laguerre").

    Parameters
    ----------
    a, M : array_like, shape (n_u,)
        Poles and orders per input (validated by
        :func:`auvdmpc.mpc.laguerre.laguerre_block_basis`).
    Np : int
        Prediction horizon; ``du(k+l) = bar L(l)^T bar K`` for ``l = 0 .. Np-1``.
    """
    block = laguerre_block_basis(a, M, Np)
    n_inputs = len(np.atleast_1d(np.asarray(a)))
    orders = np.asarray(M, dtype=np.int64)
    columns = np.repeat(np.arange(n_inputs), orders)
    dense = block.reshape(Np, n_inputs, block.shape[1])
    values = dense[:, columns, np.arange(block.shape[1])]
    return IncrementBasis("laguerre", n_inputs, values, columns)


@dataclass(frozen=True, eq=False)
class Prediction:
    """Condensed prediction ``Y = Phi x(k) + Gamma z + offset`` (eqs. 23, 37, 49)."""

    Phi: FloatArray
    """Free-response map H_ix, shape (Np * n_y, n_x)."""
    Gamma: FloatArray
    """Decision map (H_iu, or mu^T for Laguerre), shape (Np * n_y, n_z)."""
    offset: FloatArray
    """Constant term (bar D_iv of (37) / D^l of (49)), shape (Np * n_y,)."""
    n_outputs: int
    """Output dimension n_y."""

    def outputs(self, x0: FloatArray, z: FloatArray) -> FloatArray:
        """Return the predicted outputs, shape (Np, n_y); row ``l-1`` is ``y(k+l|k)``."""
        return (self.Phi @ x0 + self.Gamma @ z + self.offset).reshape(-1, self.n_outputs)


@njit(cache=True)
def kinematics_entries(theta: float, psi: float) -> tuple[float, ...]:
    """The non-zero entries of J of eq. (3), row by row, as a tuple of scalars.

    ``(J00, J01, J02, J10, J11, J12, J20, J22, J33, J44)``; scalars only, so the compiled
    prediction loops call it without allocation or reference counting.
    """
    cth = np.cos(theta)
    sth = np.sin(theta)
    cps = np.cos(psi)
    sps = np.sin(psi)
    return (cps * cth, -sps, cps * sth, sps * cth, cps, sps * sth, -sth, cth, 1.0, 1.0 / cth)


@njit(cache=True)
def integrator_chain_kernel(
    nominal: FloatArray,
    Ts: float,
    columns: IntArray,
    values: FloatArray,
    cum_jac: FloatArray,
    gamma: FloatArray,
) -> None:
    """Fill ``cum_jac[l] = P_l = Ts sum_{m<l} J(nominal_m)`` and ``gamma[l-1] = dy(k+l)/dz``.

    Compiled core of :func:`integrator_chain_prediction` (shapes (Np+1, 5, 5) and
    (Np, 5, n_z)); ``gamma[l-1][:, c] = (P_l - P_j) e_p values[j, c]`` summed over j < l.
    """
    Np = nominal.shape[0]
    n_z = columns.shape[0]
    cum_jac[0, :, :] = 0.0
    for m in range(Np):
        for r in range(5):
            for s in range(5):
                cum_jac[m + 1, r, s] = cum_jac[m, r, s]
        entries = kinematics_entries(nominal[m, 3], nominal[m, 4])
        cum_jac[m + 1, 0, 0] += Ts * entries[0]
        cum_jac[m + 1, 0, 1] += Ts * entries[1]
        cum_jac[m + 1, 0, 2] += Ts * entries[2]
        cum_jac[m + 1, 1, 0] += Ts * entries[3]
        cum_jac[m + 1, 1, 1] += Ts * entries[4]
        cum_jac[m + 1, 1, 2] += Ts * entries[5]
        cum_jac[m + 1, 2, 0] += Ts * entries[6]
        cum_jac[m + 1, 2, 2] += Ts * entries[7]
        cum_jac[m + 1, 3, 3] += Ts * entries[8]
        cum_jac[m + 1, 4, 4] += Ts * entries[9]
    # Running sums over j < l of P_j e_p(c) values[j, c] and of values[j, c].
    acc = np.zeros((5, n_z))
    count = np.zeros(n_z)
    for l in range(1, Np + 1):
        j = l - 1
        for c in range(n_z):
            vjc = values[j, c]
            if vjc != 0.0:
                p = columns[c]
                count[c] += vjc
                for r in range(5):
                    acc[r, c] += cum_jac[j, r, p] * vjc
        for c in range(n_z):
            p = columns[c]
            for r in range(5):
                gamma[j, r, c] = cum_jac[l, r, p] * count[c] - acc[r, c]


def integrator_chain_prediction(
    nominal: FloatArray, Ts: float, basis: IncrementBasis
) -> Prediction:
    """Outer-loop prediction (19)-(23) with J evaluated along a nominal trajectory.

    State ``x = [eta(k); v(k-1)]`` (10), output ``y = eta``. ``y(k+l) = eta(k) + P_l v(k-1)
    + sum_{j<l} (P_l - P_j) du(k+j)`` with ``P_l = Ts sum_{m<l} J(nominal_m)``.

    Parameters
    ----------
    nominal : ndarray, shape (Np, 5)
        Row ``m`` is the pose ``eta(k+m)`` at which ``J_m`` is evaluated (only theta and
        psi matter). A constant sequence gives the paper's frozen J (19).
    Ts : float
        Sampling period.
    basis : IncrementBasis
        Decision-to-increment map over the same Np.
    """
    nominal = np.ascontiguousarray(nominal, dtype=float)
    Np = basis.horizon
    if nominal.shape != (Np, 5):
        raise ValueError(f"nominal: expected shape ({Np}, 5), got {nominal.shape}")
    cum_jac = np.empty((Np + 1, 5, 5))
    gamma = np.empty((Np, 5, basis.n_parameters))
    integrator_chain_kernel(nominal, float(Ts), basis.input_of_column, basis.values, cum_jac, gamma)
    phi = np.zeros((Np, 5, 10))
    phi[:, :, :5] = np.eye(5)
    phi[:, :, 5:] = cum_jac[1:]
    return Prediction(
        phi.reshape(Np * 5, 10), gamma.reshape(Np * 5, -1), np.zeros(Np * 5), n_outputs=5
    )


@njit(cache=True)
def lti_kernel(
    A: FloatArray,
    B: FloatArray,
    C: FloatArray,
    D: FloatArray,
    columns: IntArray,
    values: FloatArray,
    phi: FloatArray,
    gamma: FloatArray,
    offset: FloatArray,
) -> None:
    """Fill blocks ``l = 0..Np`` of ``C A^l``, of the Toeplitz Gamma and of ``sum_{m<l} C A^m D``.

    Compiled core of :func:`lti_prediction`; output shapes (Np+1, n_y, n_x),
    (Np+1, n_y, n_z) and (Np+1, n_y); block 0 is the current sample (``C``, 0, 0).
    """
    Np = values.shape[0]
    ny = C.shape[0]
    n_z = columns.shape[0]
    nx = A.shape[0]
    nu = B.shape[1]
    # markov[m] = C A^m B, the response of y(k+m+1) to an input at k. Explicit loops: the
    # matrices are tiny and a matrix product would allocate at every step.
    markov = np.empty((Np, ny, nu))
    phi[0, :, :] = C
    offset[0, :] = 0.0
    for m in range(Np):
        for r in range(ny):
            for c in range(nu):
                total = 0.0
                for k in range(nx):
                    total += phi[m, r, k] * B[k, c]
                markov[m, r, c] = total
            total = offset[m, r]
            for k in range(nx):
                total += phi[m, r, k] * D[k]
            offset[m + 1, r] = total
            for c in range(nx):
                total = 0.0
                for k in range(nx):
                    total += phi[m, r, k] * A[k, c]
                phi[m + 1, r, c] = total
    gamma[0, :, :] = 0.0
    for l in range(1, Np + 1):
        for c in range(n_z):
            p = columns[c]
            for r in range(ny):
                total = 0.0
                for j in range(l):
                    total += markov[l - 1 - j, r, p] * values[j, c]
                gamma[l, r, c] = total


def _lti_blocks(
    A: FloatArray, B: FloatArray, C: FloatArray, D: FloatArray, basis: IncrementBasis
) -> tuple[FloatArray, FloatArray, FloatArray]:
    Np = basis.horizon
    ny, nx = C.shape
    if A.shape != (nx, nx) or B.shape != (nx, basis.n_inputs) or D.shape != (nx,):
        raise ValueError(
            f"A, B, D: expected shapes ({nx}, {nx}), ({nx}, {basis.n_inputs}) and ({nx},), got "
            f"{A.shape}, {B.shape} and {D.shape}"
        )
    phi = np.empty((Np + 1, ny, nx))
    gamma = np.empty((Np + 1, ny, basis.n_parameters))
    offset = np.empty((Np + 1, ny))
    lti_kernel(A, B, C, D, basis.input_of_column, basis.values, phi, gamma, offset)
    return phi, gamma, offset


def lti_prediction(
    A: FloatArray, B: FloatArray, C: FloatArray, D: FloatArray, basis: IncrementBasis
) -> Prediction:
    """Prediction of ``x(k+1) = A x + B du + D``, ``y = C x`` with constant A (35)-(37).

    ``Phi`` stacks ``C A^l``, ``Gamma`` the Toeplitz blocks ``C A^(l-1-j) B`` times the
    basis, ``offset`` the sums ``C sum_{m<l} A^m D`` (bar D_iv of (37)).

    Parameters
    ----------
    A : ndarray, shape (n_x, n_x)
    B : ndarray, shape (n_x, n_u)
    C : ndarray, shape (n_y, n_x)
    D : ndarray, shape (n_x,)
    basis : IncrementBasis
    """
    A, B, C, D = (np.ascontiguousarray(v, dtype=float) for v in (A, B, C, D))
    phi, gamma, offset = _lti_blocks(A, B, C, D, basis)
    ny = C.shape[0]
    return Prediction(
        phi[1:].reshape(-1, C.shape[1]),
        gamma[1:].reshape(-1, basis.n_parameters),
        offset[1:].reshape(-1),
        n_outputs=ny,
    )


@njit(cache=True)
def chain_over_velocity_kernel(
    nominal: FloatArray,
    Ts: float,
    vel_phi: FloatArray,
    vel_gamma: FloatArray,
    phi_eta: FloatArray,
    gamma_eta: FloatArray,
) -> None:
    """Accumulate ``eta(k+l) = eta(k) + Ts sum_{m<l} J_m nu(k+m)`` over velocity blocks.

    ``vel_phi`` (Np+1, 5, n_v) and ``vel_gamma`` (Np+1, 5, n_z) are the velocity blocks of
    :func:`lti_kernel` (block m is nu(k+m)); the outputs ``phi_eta`` (Np, 5, 5 + n_v) and
    ``gamma_eta`` (Np, 5, n_z) are those of eta(k+l), l = 1..Np, for the state
    ``[eta; x_v]``.
    """
    Np = nominal.shape[0]
    nxv = vel_phi.shape[2]
    n_z = vel_gamma.shape[2]
    acc_phi = np.zeros((5, nxv))
    acc_gamma = np.zeros((5, n_z))
    J = np.zeros((5, 5))
    for l in range(1, Np + 1):
        m = l - 1
        e = kinematics_entries(nominal[m, 3], nominal[m, 4])
        J[0, 0], J[0, 1], J[0, 2] = e[0], e[1], e[2]
        J[1, 0], J[1, 1], J[1, 2] = e[3], e[4], e[5]
        J[2, 0], J[2, 2] = e[6], e[7]
        J[3, 3], J[4, 4] = e[8], e[9]
        for r in range(5):
            for s in range(5):
                tj = Ts * J[r, s]
                if tj != 0.0:
                    for c in range(nxv):
                        acc_phi[r, c] += tj * vel_phi[m, s, c]
                    for c in range(n_z):
                        acc_gamma[r, c] += tj * vel_gamma[m, s, c]
        for r in range(5):
            for c in range(5):
                phi_eta[m, r, c] = 1.0 if r == c else 0.0
            for c in range(nxv):
                phi_eta[m, r, 5 + c] = acc_phi[r, c]
            for c in range(n_z):
                gamma_eta[m, r, c] = acc_gamma[r, c]


def single_loop_prediction(
    nominal: FloatArray,
    Ts: float,
    Ad: FloatArray,
    Bd: FloatArray,
    basis: IncrementBasis,
) -> Prediction:
    """Scheme (c) prediction: state ``[eta; nu; tau(k-1)]`` (15), force increments in.

    ``nu(k+1) = Ad nu(k) + Bd tau(k)``, ``tau(k) = tau(k-1) + du(k)`` (the model (34)
    without a disturbance estimate) and ``eta(k+1) = eta(k) + Ts J_l nu(k)`` with
    ``J_l = J(nominal_l)``. The output is ``y = [eta; nu]`` (10): the positions for the
    cost and collision rows, the velocities for the soft bounds (24).

    Parameters
    ----------
    nominal : ndarray, shape (Np, 5)
        Poses at which J is evaluated (row m for ``eta(k+m)``).
    Ts : float
        Sampling period.
    Ad, Bd : ndarray, shape (5, 5)
        Discretised velocity dynamics (34).
    basis : IncrementBasis
        Force-increment basis over Np.
    """
    nominal = np.ascontiguousarray(nominal, dtype=float)
    Np = basis.horizon
    if nominal.shape != (Np, 5):
        raise ValueError(f"nominal: expected shape ({Np}, 5), got {nominal.shape}")
    A, B = velocity_force_model(np.asarray(Ad, dtype=float), np.asarray(Bd, dtype=float))
    C = np.hstack([np.eye(5), np.zeros((5, 5))])
    vel_phi, vel_gamma, _ = _lti_blocks(A, B, C, np.zeros(10), basis)
    n_z = basis.n_parameters
    phi_eta = np.empty((Np, 5, 15))
    gamma_eta = np.empty((Np, 5, n_z))
    chain_over_velocity_kernel(nominal, float(Ts), vel_phi, vel_gamma, phi_eta, gamma_eta)
    phi = np.zeros((Np, 10, 15))
    phi[:, :5] = phi_eta
    phi[:, 5:, 5:] = vel_phi[1:]
    gamma = np.concatenate([gamma_eta, vel_gamma[1:]], axis=1)
    return Prediction(
        phi.reshape(Np * 10, 15), gamma.reshape(Np * 10, n_z), np.zeros(Np * 10), n_outputs=10
    )


@njit(cache=True)
def free_response_error(
    phi: FloatArray,
    offset: FloatArray,
    x0: FloatArray,
    reference: FloatArray,
    weight: FloatArray,
    first: int,
    free: FloatArray,
    error: FloatArray,
    row_weight: FloatArray,
) -> None:
    """Free response ``phi[first+l] x0 + offset[first+l]``, its error and the row weights.

    ``reference`` (Np, n_y) is the target of output block l; the error and weights are
    stacked row-major (shape (Np * n_y,)) as the cost of :func:`auvdmpc.mpc.qp.quadratic_cost`
    expects, with ``weight`` (n_y,) repeated on every block.
    """
    Np, ny = reference.shape
    nx = x0.shape[0]
    for l in range(Np):
        for r in range(ny):
            val = offset[first + l, r]
            for c in range(nx):
                val += phi[first + l, r, c] * x0[c]
            free[l, r] = val
            error[l * ny + r] = val - reference[l, r]
            row_weight[l * ny + r] = weight[r]


def velocity_force_model(Ad: FloatArray, Bd: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Augmented matrices of (35): state ``[nu; tau(k-1)]``, input ``du_tau``.

    Returns
    -------
    A : ndarray, shape (10, 10)
        ``[[Ad, Bd], [0, I]]``.
    B : ndarray, shape (10, 5)
        ``[Bd; I]``.
    """
    if Ad.shape != (5, 5) or Bd.shape != (5, 5):
        raise ValueError(f"Ad, Bd: expected shapes (5, 5), got {Ad.shape} and {Bd.shape}")
    A = np.zeros((10, 10))
    A[:5, :5] = Ad
    A[:5, 5:] = Bd
    A[5:, 5:] = np.eye(5)
    B = np.vstack([Bd, np.eye(5)])
    return A, B


@dataclass(frozen=True, eq=False)
class IncrementConstraints:
    """Constant rows of the increment and amplitude bounds, eqs. (24)-(25), (38)-(39).

    For the standard basis the increments are simple bounds on ``z`` and the amplitudes
    ``u(k+i) = u(k-1) + sum_{j<=i} du(k+j)`` two-sided rows (the ``I_eta1`` rows of (29)
    and ``I_v1`` of (40)); for a Laguerre basis both are rows, ``bar L(i)^T K`` (50) and
    ``sum_{j<=i} bar L(j)^T K`` (51). Only the bounds change with ``u(k-1)``.
    """

    A: FloatArray
    """Row matrix, shape (m, n_z)."""
    z_lower: FloatArray
    """Simple lower bounds on z (increment bounds, or -inf), shape (n_z,)."""
    z_upper: FloatArray
    """Simple upper bounds on z, shape (n_z,)."""
    row_input: IntArray
    """Input of each row, shape (m,)."""
    row_cumulative: NDArray[np.bool_]
    """Whether a row bounds the amplitude (True) or the increment (False), shape (m,)."""
    base_lower: FloatArray
    """Row lower bounds for u(k-1) = 0, shape (m,)."""
    base_upper: FloatArray
    """Row upper bounds for u(k-1) = 0, shape (m,)."""
    n_inputs: int
    """Number of inputs n_u."""
    previous_map: FloatArray = field(init=False)
    """Shape (m, n_u): ``previous_map @ u(k-1)`` is what the amplitude rows subtract."""

    def __post_init__(self) -> None:
        m = self.row_input.shape[0]
        mapping = np.zeros((m, self.n_inputs))
        mapping[np.arange(m), self.row_input] = self.row_cumulative
        object.__setattr__(self, "previous_map", _readonly(mapping))

    def row_bounds(self, previous: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return ``(bl, bu)`` of the rows for the previous input ``u(k-1)`` (n_u,)."""
        shift = self.previous_map @ previous
        return self.base_lower - shift, self.base_upper - shift


def increment_constraints(
    basis: IncrementBasis,
    samples: tuple[int, ...] | None,
    increment_lower: ArrayLike,
    increment_upper: ArrayLike,
    amplitude_lower: ArrayLike,
    amplitude_upper: ArrayLike,
) -> IncrementConstraints:
    """Build the bound rows of a loop at the given horizon samples.

    Parameters
    ----------
    basis : IncrementBasis
        Decision-to-increment map.
    samples : tuple of int or None
        0-based samples ``i`` where ``du(k+i)`` and ``u(k+i)`` are bounded; None = all.
        In the standard form samples past ``Nc - 1`` repeat ``u(k+Nc-1)`` and are merged.
    increment_lower, increment_upper : array_like, shape (n_u,)
        Bounds of the increments (25) / (38).
    amplitude_lower, amplitude_upper : array_like, shape (n_u,)
        Bounds of the amplitudes (24) / (39).
    """
    n_u = basis.n_inputs
    inc_lo, inc_hi, amp_lo, amp_hi = (
        np.asarray(v, dtype=float).reshape(n_u)
        for v in (increment_lower, increment_upper, amplitude_lower, amplitude_upper)
    )
    chosen = range(basis.horizon) if samples is None else samples
    rows: list[FloatArray] = []
    inputs: list[int] = []
    cumulative: list[bool] = []
    seen: set[tuple[bool, int, bytes]] = set()
    # Construction time only: collect the rows once, dropping empty and repeated ones
    # (the same row with the same bounds adds nothing but degeneracy).
    for kind_cumulative in (False, True):
        if not kind_cumulative and basis.kind == "blocking":
            continue  # increments are simple bounds on z
        source = basis.cumulative if kind_cumulative else basis.matrix
        for i in chosen:
            for p in range(n_u):
                row = source[i * n_u + p]
                key = (kind_cumulative, p, row.tobytes())
                if not np.any(row) or key in seen:
                    continue
                seen.add(key)
                rows.append(row)
                inputs.append(p)
                cumulative.append(kind_cumulative)
    n_z = basis.n_parameters
    A = np.array(rows) if rows else np.zeros((0, n_z))
    row_input = np.array(inputs, dtype=np.int64)
    row_cum = np.array(cumulative, dtype=bool)
    if basis.kind == "blocking":
        z_lower = inc_lo[basis.input_of_column].copy()
        z_upper = inc_hi[basis.input_of_column].copy()
    else:
        z_lower = np.full(n_z, -np.inf)
        z_upper = np.full(n_z, np.inf)
    base_lower = np.where(row_cum, amp_lo[row_input], inc_lo[row_input])
    base_upper = np.where(row_cum, amp_hi[row_input], inc_hi[row_input])
    return IncrementConstraints(
        _readonly(A),
        _readonly(z_lower),
        _readonly(z_upper),
        _readonly(row_input),
        _readonly(row_cum),
        _readonly(base_lower),
        _readonly(base_upper),
        n_u,
    )
