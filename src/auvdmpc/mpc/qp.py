"""Dense QP problems and the solvers behind the controllers.

Every controller solves, once per period,

    minimise   1/2 z^T H z + f^T z
    subject to lb <= z <= ub          (simple bounds, +-inf allowed)
               bl <= A z <= bu        (two-sided rows, +-inf allowed)

which is (32), (42) and (53) of Zhang et al. (2023) with the one-sided rows of (29) and
(40) written as two-sided rows and the box limits as simple bounds (measured on this
machine class: 1.3-1.6x faster in DAQP than one-sided ``A z <= b``).

Backends
--------
:class:`DaqpSolver`
    DAQP (dual active set) through a persistent ``daqp.Model`` (:class:`DaqpWorkspace`):
    set up again only when the problem dimensions change, otherwise updated in place so
    that the previous working set is the warm start; on a new setup the caller's primal
    guess (the shifted previous solution) seeds the working set. The controllers split
    their QPs into exact blocks, each with its own workspace (:mod:`auvdmpc.mpc.blocks`).
:class:`QpsolversSolver`
    Any solver of the ``qpsolvers`` package (outside the hot path).
:class:`CvxpyReference`
    The same QP written in cvxpy and solved by Clarabel with tight tolerances: a readable
    reference for tests and benchmarks.

No backend raises on a numerical failure: :meth:`QPSolver.solve` returns a
:class:`QpSolution` with ``success = False`` and the controllers fall back.
"""

from __future__ import annotations

import importlib.util
import time
import warnings
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import daqp
import numpy as np
from numba import njit
from numpy.typing import NDArray

# the logged codes, re-exported for the controllers (their home is layer 0)
from auvdmpc.log_codes import LoopSlot as LoopSlot
from auvdmpc.log_codes import QpStatus as QpStatus

FloatArray = NDArray[np.float64]

#: DAQP's own default ``primal_tol``. A QP on which DAQP stops without an answer at a
#: tighter tolerance, for a reason other than the problem's (cycling, the iteration
#: limit, a flag it does not document), is solved once more at this one
#: (docs/decisions.md "QP solver").
RELAXED_PRIMAL_TOLERANCE = 1.0e-6

#: Exit flag reported by :class:`DaqpWorkspace` (not DAQP's) for an optimum found at
#: :data:`RELAXED_PRIMAL_TOLERANCE` after a stop at the set tolerance.
RELAXED_OPTIMAL = 101

#: The status string of a :data:`RELAXED_OPTIMAL` answer (:class:`SolveStats`).
RELAXED_STATUS = "optimal_relaxed"

#: DAQP's exit flag of an optimum (the only answer a loop uses).
DAQP_OPTIMAL = 1

#: DAQP exit flags after which a second solve at another tolerance is tried.
_RETRIED_FLAGS = frozenset({-2, -4})

#: DAQP exit flags (daqp constants.h) and the status strings reported for them.
_DAQP_STATUS = {
    2: "soft_optimal",
    1: "optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration_limit",
    -5: "nonconvex",
    -6: "overdetermined_initial",
    -7: "time_limit",
    -8: "unsupported",
    RELAXED_OPTIMAL: RELAXED_STATUS,
}


@dataclass(frozen=True, slots=True, eq=False)
class QpProblem:
    """A dense convex QP with simple bounds and two-sided rows (module docstring).

    Shapes are checked on construction (cheap); the values are the caller's
    responsibility (the controllers build them from validated settings).
    """

    H: FloatArray
    """Symmetric positive definite Hessian, shape (n, n)."""
    f: FloatArray
    """Linear term, shape (n,)."""
    lb: FloatArray
    """Lower simple bounds, shape (n,), -inf allowed."""
    ub: FloatArray
    """Upper simple bounds, shape (n,), +inf allowed."""
    A: FloatArray
    """Row matrix, shape (m, n); m may be 0."""
    bl: FloatArray
    """Lower row bounds, shape (m,), -inf allowed."""
    bu: FloatArray
    """Upper row bounds, shape (m,), +inf allowed."""

    def __post_init__(self) -> None:
        n = self.f.shape[0]
        m = self.A.shape[0]
        if (
            self.H.shape != (n, n)
            or self.lb.shape != (n,)
            or self.ub.shape != (n,)
            or self.A.shape != (m, n)
            or self.bl.shape != (m,)
            or self.bu.shape != (m,)
        ):
            raise ValueError(
                "QpProblem: inconsistent shapes H "
                f"{self.H.shape}, f {self.f.shape}, lb {self.lb.shape}, ub {self.ub.shape}, "
                f"A {self.A.shape}, bl {self.bl.shape}, bu {self.bu.shape}; expected "
                "(n, n), (n,), (n,), (n,), (m, n), (m,), (m,)"
            )

    @property
    def n_variables(self) -> int:
        """Number of decision variables n."""
        return int(self.f.shape[0])

    @property
    def n_rows(self) -> int:
        """Number of two-sided rows m."""
        return int(self.A.shape[0])

    def objective(self, z: FloatArray) -> float:
        """Return ``1/2 z^T H z + f^T z``."""
        return float(0.5 * z @ self.H @ z + self.f @ z)


@dataclass(frozen=True, slots=True)
class QpSolution:
    """What a backend returns: the primal solution and the solver's own report."""

    x: FloatArray | None
    """Primal solution, shape (n,), or None when no usable point was returned."""
    success: bool
    """Whether ``x`` is an optimal solution within the solver's tolerances."""
    status: str
    """``'optimal'``, ``'infeasible'``, ``'iteration_limit'``, ``'error: ...'``, ..."""
    iterations: int
    """Solver iterations (-1 when the backend does not report them)."""
    solve_time: float
    """Time in the solver [s]: DAQP's own timing, else the wall time of the call."""
    active_set_size: int
    """Number of active constraints at the solution (-1 when not reported)."""


@dataclass(slots=True)
class SolveStats:
    """Per-solve statistics every controller reports (docs/architecture.md).

    A plain record, built twice per vehicle and period: a frozen dataclass costs four
    times as much to construct (0.8 against 0.2 us, BENCHMARKS.md).
    """

    status: str
    """Solver status string (see :class:`QpSolution`); ``'not_run'`` if never solved."""
    iterations: int
    """Solver iterations (-1 if not reported)."""
    solve_time: float
    """Time inside the solver [s] (the solver's own timing where it has one)."""
    active_set_size: int
    """Active constraints at the solution (-1 if not reported)."""
    slack: float
    """Collision-avoidance slack used (m); 0 when no collision rows were present."""
    fallback: bool
    """Whether the applied move came from a fallback instead of the QP."""


# The logged codes as plain ints: an enum member costs an attribute lookup through its
# class, per vehicle and period (BENCHMARKS.md "Side by side").
_SOLVED, _FALLBACK, _RELAXED = int(QpStatus.SOLVED), int(QpStatus.FALLBACK), int(QpStatus.RELAXED)


def qp_status_code(stats: SolveStats) -> int:
    """The :class:`QpStatus` of one solve as a plain int (what ``qp_status`` logs)."""
    if stats.fallback:
        return _FALLBACK
    return _RELAXED if stats.status == RELAXED_STATUS else _SOLVED


@runtime_checkable
class QPSolver(Protocol):
    """A QP backend: ``solve(problem, warm_start) -> QpSolution``, never raising."""

    name: str

    def solve(self, problem: QpProblem, warm_start: FloatArray | None = None) -> QpSolution:
        """Solve ``problem``; ``warm_start`` is an optional primal guess of shape (n,)."""
        ...


@njit(cache=True)
def weighted_gram(
    G: FloatArray,
    weights: FloatArray,
    error: FloatArray,
    R: FloatArray,
    work: FloatArray,
    H: FloatArray,
    f: FloatArray,
) -> bool:
    """Compiled core of :func:`quadratic_cost` writing into preallocated arrays.

    ``work`` (same shape as ``G``) receives ``diag(w) G``. Returns whether ``H`` and ``f``
    are finite (a non-finite input shows up here).
    """
    m, n = G.shape
    for i in range(m):
        wi = weights[i]
        for j in range(n):
            work[i, j] = G[i, j] * wi
    np.dot(work.T, G, H)
    np.dot(work.T, error, f)
    finite = True
    for i in range(n):
        if not np.isfinite(f[i]):
            finite = False
        for j in range(n):
            H[i, j] += R[i, j]
            if not np.isfinite(H[i, j]):
                finite = False
    return finite


def quadratic_cost(
    Gamma: FloatArray, weights: FloatArray, error: FloatArray, R: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Return ``H = Gamma^T diag(w) Gamma + R`` and ``f = Gamma^T diag(w) error``.

    With ``Y = free + Gamma z`` and ``error = free - target`` this is the QP form of
    ``sum ||Y - target||^2_w + z^T R z`` halved, i.e. W and f of (32), (42) and (53).

    Parameters
    ----------
    Gamma : ndarray, shape (m, n)
    weights : ndarray, shape (m,)
        Diagonal output weights.
    error : ndarray, shape (m,)
        Free response minus target.
    R : ndarray, shape (n, n)
        Decision weight (bar R of (32), or R on K of (52)).
    """
    G = np.ascontiguousarray(Gamma, dtype=float)
    n = G.shape[1]
    H = np.empty((n, n))
    f = np.empty(n)
    weighted_gram(
        G,
        np.ascontiguousarray(weights, dtype=float),
        np.ascontiguousarray(error, dtype=float),
        np.ascontiguousarray(R, dtype=float),
        np.empty_like(G),
        H,
        f,
    )
    return H, f


def _failure(status: str, started: float) -> QpSolution:
    return QpSolution(None, False, status, -1, time.perf_counter() - started, -1)


#: Exit flag reported by :class:`DaqpWorkspace` when DAQP raised an exception.
DAQP_RAISED = -100

#: Iterations reported by :class:`DaqpWorkspace` when the setup or update itself failed
#: (or DAQP raised): no solve was attempted.
SETUP_FAILED = -1


def daqp_status(exitflag: int) -> str:
    """The status string of a DAQP exit flag (``'optimal'``, ``'infeasible'``, ...)."""
    return _DAQP_STATUS.get(int(exitflag), f"exitflag {int(exitflag)}")


class DaqpWorkspace:
    """One persistent ``daqp.Model`` over caller-owned arrays of fixed dimensions.

    DAQP keeps pointers to the arrays it is set up with, so the caller writes each new
    problem into ``H``, ``f``, ``A``, ``bupper``, ``blower`` in place (a compiled kernel can
    fill them directly) and calls :meth:`solve`, which refreshes the model with
    ``update`` (the previous working set is the warm start) or, the first time and after
    a failure, sets it up (seeding the working set from an optional primal guess).

    Parameters
    ----------
    H : ndarray, shape (n, n)
    f : ndarray, shape (n,)
    A : ndarray, shape (m, n)
    bupper, blower : ndarray, shape (n + m,)
        Simple bounds on the n variables first, then the m rows (DAQP's layout).
    settings : dict
        DAQP settings (``iter_limit``, ``primal_tol``).
    """

    def __init__(
        self,
        H: FloatArray,
        f: FloatArray,
        A: FloatArray,
        bupper: FloatArray,
        blower: FloatArray,
        settings: dict[str, Any],
    ) -> None:
        n, m = f.shape[0], A.shape[0]
        for name, arr, shape in (
            ("H", H, (n, n)),
            ("f", f, (n,)),
            ("A", A, (m, n)),
            ("bupper", bupper, (n + m,)),
            ("blower", blower, (n + m,)),
        ):
            if arr.shape != shape or arr.dtype != np.float64 or not arr.flags.c_contiguous:
                raise ValueError(
                    f"{name}: expected a C-contiguous float64 array of shape {shape}, got "
                    f"{arr.dtype} {arr.shape}"
                )
        self.H = H
        self.f = f
        self.A = A
        self.bupper = bupper
        self.blower = blower
        self._settings = dict(settings)
        #: Whether a stopped solve may be answered again at a wider tolerance (:meth:`solve`).
        self._may_relax = (
            self._settings.get("primal_tol", RELAXED_PRIMAL_TOLERANCE) < RELAXED_PRIMAL_TOLERANCE
        )
        self._sense = np.zeros(n + m, dtype=np.int32)
        self._model: daqp.Model | None = None
        #: Number of full setups (first solve, and recovery after a failure).
        self.setups = 0
        #: The message of the last exception DAQP raised (exit flag DAQP_RAISED).
        self.last_error = ""
        #: Number of solves answered at :data:`RELAXED_PRIMAL_TOLERANCE` (:meth:`solve`).
        self.relaxed_solves = 0

    def status(self, exitflag: int, iterations: int) -> str:
        """The status string of a :meth:`solve` that returned ``exitflag`` and
        ``iterations`` (the exception's message, ``setup_failed``, else DAQP's status)."""
        if exitflag == DAQP_RAISED:
            return f"error: {self.last_error}"
        if iterations == SETUP_FAILED:
            return f"setup_failed ({exitflag})"
        return daqp_status(exitflag)

    @property
    def shape(self) -> tuple[int, int]:
        """(number of variables n, number of rows m)."""
        return int(self.f.shape[0]), int(self.A.shape[0])

    @property
    def is_set_up(self) -> bool:
        """Whether a model exists (else the next solve sets one up, using a warm start)."""
        return self._model is not None

    def invalidate(self) -> None:
        """Drop the model (the next solve sets it up again, without the old working set)."""
        self._model = None

    def solve(
        self, warm_start: FloatArray | None = None, rows_changed: bool = True
    ) -> tuple[FloatArray | None, int, int, float, int]:
        """Solve the problem now held by the arrays.

        Parameters
        ----------
        warm_start : ndarray, shape (n,), optional
            Primal guess, used only when the model is (re)built.
        rows_changed : bool
            Whether ``A`` changed since the last solve (H, f and the bounds are always
            refreshed); passing False skips re-reading A.

        Returns
        -------
        x : ndarray or None
            The solution, None unless DAQP reports optimal with a finite point.
        exitflag : int
            DAQP's exit flag (see :func:`daqp_status`); :data:`RELAXED_OPTIMAL` when the
            answer came from the second solve at :data:`RELAXED_PRIMAL_TOLERANCE` (the
            first stopped: cycling, iteration limit, a flag DAQP does not document; the
            iterations and time are those of both); :data:`DAQP_RAISED` when DAQP raised
            (message in ``last_error``); the setup's flag when setup failed.
        iterations : int
        solve_time : float
            DAQP's own ``solve_time`` [s].
        active : int
            Number of active constraints.
        """
        attempt = self._attempt(self._settings, warm_start, rows_changed)
        _, exitflag, iterations, solve_time, _ = attempt
        if exitflag == DAQP_OPTIMAL or not self._retries(exitflag):
            return attempt
        # a stop of the method, not a verdict on the problem: once more, from a new model
        # at DAQP's own tolerance (docs/decisions.md "QP solver")
        relaxed = {**self._settings, "primal_tol": RELAXED_PRIMAL_TOLERANCE}
        x, _, more_iterations, more_time, active = self._attempt(relaxed, warm_start, True)
        self._model = None  # the next solve sets up again at the set tolerance
        iterations = max(iterations, 0) + max(more_iterations, 0)
        solve_time += more_time
        if x is None:
            return None, exitflag, iterations, solve_time, active
        self.relaxed_solves += 1
        return x, RELAXED_OPTIMAL, iterations, solve_time, active

    def _retries(self, exitflag: int) -> bool:
        """Whether a stop with ``exitflag`` is solved again at the relaxed tolerance: DAQP
        cycled, ran out of iterations or returned a flag it does not document, at a
        tolerance tighter than :data:`RELAXED_PRIMAL_TOLERANCE`."""
        if not self._may_relax:
            return False
        return exitflag in _RETRIED_FLAGS or exitflag not in _DAQP_STATUS

    def _attempt(
        self, settings: dict[str, Any], warm_start: FloatArray | None, rows_changed: bool
    ) -> tuple[FloatArray | None, int, int, float, int]:
        """One solve (see :meth:`solve`): the model refreshed, or set up with ``settings``."""
        try:
            if self._model is None:
                model = daqp.Model()
                model.settings = settings
                if warm_start is not None:
                    flag = model.setup(
                        self.H, self.f, self.A, self.bupper, self.blower, self._sense,
                        primal_start=warm_start,
                    )[0]  # fmt: skip
                else:
                    flag = model.setup(
                        self.H, self.f, self.A, self.bupper, self.blower, self._sense
                    )[0]
                self.setups += 1
                self._model = model
            elif rows_changed:
                flag = self._model.update(
                    H=self.H, f=self.f, A=self.A, bupper=self.bupper, blower=self.blower
                )
            else:
                flag = self._model.update(
                    H=self.H, f=self.f, bupper=self.bupper, blower=self.blower
                )
            if flag < 0:
                self._model = None
                return None, int(flag), SETUP_FAILED, 0.0, -1
            x, _fval, exitflag, info = self._model.solve()
        except Exception as exc:  # a backend failure must never escape a controller
            self._model = None
            self.last_error = f"{type(exc).__name__}: {exc}"
            return None, DAQP_RAISED, SETUP_FAILED, 0.0, -1
        exitflag = int(exitflag)
        lam = info["lam"]
        active = int(np.count_nonzero(lam))
        iterations = int(info["iterations"])
        solve_time = float(info["solve_time"])
        if exitflag != DAQP_OPTIMAL or not np.isfinite(x).all():
            # Start from scratch next time: a failed working set is a poor warm start.
            self._model = None
            return None, exitflag, iterations, solve_time, active
        return x, exitflag, iterations, solve_time, active


def allocate_workspace(n: int, m: int, settings: dict[str, Any]) -> DaqpWorkspace:
    """A :class:`DaqpWorkspace` over freshly allocated arrays for n variables and m rows."""
    return DaqpWorkspace(
        np.zeros((n, n)),
        np.zeros(n),
        np.zeros((m, n)),
        np.zeros(n + m),
        np.zeros(n + m),
        settings,
    )


class DaqpSolver:
    """DAQP through a persistent ``daqp.Model`` (dual active set, warm-started).

    The model keeps pointers to the arrays it was given, so the solver copies every
    problem into the buffers of a :class:`DaqpWorkspace`, allocated once per problem size.
    Controllers that split their QP into independent blocks use :meth:`workspace` to get
    further persistent models with the same settings.

    Parameters
    ----------
    max_iterations : int
        DAQP ``iter_limit``.
    tolerance : float
        DAQP ``primal_tol`` (absolute constraint violation accepted).
    """

    name = "daqp"

    def __init__(self, max_iterations: int = 1000, tolerance: float = 1e-9) -> None:
        if int(max_iterations) < 1:
            raise ValueError(f"max_iterations: expected >= 1, got {max_iterations}")
        if not tolerance > 0:
            raise ValueError(f"tolerance: expected > 0, got {tolerance}")
        self._settings = {"iter_limit": int(max_iterations), "primal_tol": float(tolerance)}
        self._workspace: DaqpWorkspace | None = None
        self._setups_before = 0
        self._relaxed_before = 0

    @property
    def settings(self) -> dict[str, Any]:
        """A copy of the DAQP settings (``iter_limit``, ``primal_tol``)."""
        return dict(self._settings)

    @property
    def setups(self) -> int:
        """Number of full setups performed (dimension changes, or recovery after failure)."""
        current = 0 if self._workspace is None else self._workspace.setups
        return self._setups_before + current

    @property
    def relaxed_solves(self) -> int:
        """Number of solves answered at :data:`RELAXED_PRIMAL_TOLERANCE` (see
        :meth:`DaqpWorkspace.solve`)."""
        current = 0 if self._workspace is None else self._workspace.relaxed_solves
        return self._relaxed_before + current

    def workspace(
        self,
        H: FloatArray,
        f: FloatArray,
        A: FloatArray,
        bupper: FloatArray,
        blower: FloatArray,
    ) -> DaqpWorkspace:
        """A new :class:`DaqpWorkspace` with this solver's settings over the given arrays."""
        return DaqpWorkspace(H, f, A, bupper, blower, self._settings)

    def solve(self, problem: QpProblem, warm_start: FloatArray | None = None) -> QpSolution:
        """Solve ``problem`` (see :class:`QPSolver`); a failure is returned, not raised."""
        started = time.perf_counter()
        n, m = problem.n_variables, problem.n_rows
        ws = self._workspace
        if ws is None or ws.shape != (n, m):
            if ws is not None:
                self._setups_before += ws.setups
                self._relaxed_before += ws.relaxed_solves
            ws = self._workspace = allocate_workspace(n, m, self._settings)
        try:
            ws.H[...] = problem.H
            ws.f[...] = problem.f
            ws.A[...] = problem.A
            ws.bupper[:n] = problem.ub
            ws.bupper[n:] = problem.bu
            ws.blower[:n] = problem.lb
            ws.blower[n:] = problem.bl
        except Exception as exc:  # a malformed problem is a failure, not an exception
            ws.invalidate()
            return _failure(f"error: {type(exc).__name__}: {exc}", started)
        guess = None
        if warm_start is not None and warm_start.shape == (n,):
            guess = np.ascontiguousarray(warm_start, dtype=float)
        x, exitflag, iterations, solve_time, active = ws.solve(guess)
        status = ws.status(exitflag, iterations)
        if iterations == SETUP_FAILED:  # no solve was attempted
            return _failure(status, started)
        return QpSolution(
            x,
            x is not None,
            status,
            iterations,
            solve_time,
            active,
        )


def _stacked_inequalities(problem: QpProblem) -> tuple[FloatArray | None, FloatArray | None]:
    """Rows ``bl <= A z <= bu`` as ``G z <= h`` with the infinite sides dropped."""
    up = np.isfinite(problem.bu)
    lo = np.isfinite(problem.bl)
    G = np.vstack([problem.A[up], -problem.A[lo]])
    h = np.concatenate([problem.bu[up], -problem.bl[lo]])
    if G.shape[0] == 0:
        return None, None
    return G, h


class QpsolversSolver:
    """Any backend of the ``qpsolvers`` package (``'qpsolvers:<name>'``).

    ``solve_time`` is the wall time of the call (the package has no common timing) and
    iterations and active-set size are not reported (-1).

    Parameters
    ----------
    solver : str
        A name in ``qpsolvers.available_solvers``.
    max_iterations, tolerance : int, float
        Passed on where the backend understands them (not every backend does).
    """

    def __init__(self, solver: str, max_iterations: int = 1000, tolerance: float = 1e-9) -> None:
        import qpsolvers

        if solver not in qpsolvers.available_solvers:
            raise ValueError(
                f"solver: expected one of {sorted(qpsolvers.available_solvers)}, got {solver!r}"
            )
        self._solver = solver
        self.name = f"qpsolvers:{solver}"
        self._options: dict[str, Any] = {}
        if solver == "daqp":
            self._options = {"iter_limit": int(max_iterations), "primal_tol": float(tolerance)}
        elif solver in ("osqp",):
            self._options = {
                "max_iter": int(max(max_iterations, 4000)),
                "eps_abs": float(tolerance),
                "eps_rel": float(tolerance),
                "polish": True,
            }
        elif solver == "clarabel":
            self._options = {"tol_gap_abs": float(tolerance), "tol_feas": float(tolerance)}

    def solve(self, problem: QpProblem, warm_start: FloatArray | None = None) -> QpSolution:
        """Solve ``problem``; a failure is returned, not raised."""
        import qpsolvers

        started = time.perf_counter()
        try:
            G, h = _stacked_inequalities(problem)
            lb = np.where(np.isfinite(problem.lb), problem.lb, -np.inf)
            ub = np.where(np.isfinite(problem.ub), problem.ub, np.inf)
            with warnings.catch_warnings():
                # dense matrices are converted for sparse backends; that is expected here
                warnings.filterwarnings("ignore", message="Converted matrix")
                x = qpsolvers.solve_qp(
                    problem.H,
                    problem.f,
                    G,
                    h,
                    lb=lb,
                    ub=ub,
                    solver=self._solver,
                    initvals=warm_start,
                    **self._options,
                )
        except Exception as exc:  # never escape a controller
            return _failure(f"error: {type(exc).__name__}: {exc}", started)
        elapsed = time.perf_counter() - started
        if x is None or not np.all(np.isfinite(x)):
            return QpSolution(None, False, "failed", -1, elapsed, -1)
        return QpSolution(np.asarray(x, dtype=float), True, "optimal", -1, elapsed, -1)


class CvxpyReference:
    """The QP written in cvxpy (readable reference; rebuilt on every call, slow).

    Solved by Clarabel (interior point) with very tight tolerances (default 1e-14): the
    controllers' QPs are ill-conditioned (R = 0.01 against Q = 100 over 20 samples, an exact
    penalty of 1e7), and at Clarabel's usual 1e-8 the solution is only good to about 1e-4.
    The interior-point answer is then refined by one KKT solve on the constraints it finds
    active (kept only if feasible with correctly signed multipliers), which makes it exact
    to rounding where Clarabel stops at ``optimal_inaccurate``. At 1e-14 Clarabel fails
    outright on about a quarter of the outer-loop QPs of a paper run (collision rows,
    measured by ``auvdmpc bench``); the solve is then repeated at the looser tolerances of
    :data:`RETRY_TOLERANCES` before a failure is reported, and the time reported covers
    every attempt.
    """

    name = "cvxpy"

    #: Tolerances tried, in order, after the first one fails (no optimal or inaccurate point).
    RETRY_TOLERANCES = (1e-11, 1e-8)

    def __init__(self, tolerance: float = 1e-14) -> None:
        self._tolerance = float(tolerance)

    def solve(self, problem: QpProblem, warm_start: FloatArray | None = None) -> QpSolution:
        """Solve ``problem`` with cvxpy; a failure is returned, not raised."""
        started = time.perf_counter()
        failure = "not_run"
        for tolerance in (self._tolerance, *self.RETRY_TOLERANCES):
            if tolerance < self._tolerance:
                continue
            x, status, iterations = self._attempt(problem, tolerance)
            if x is not None:
                refined, active = _polish(problem, x)
                return QpSolution(
                    refined, True, status, iterations, time.perf_counter() - started, active
                )
            failure = status
        return _failure(failure, started)

    @staticmethod
    def _attempt(problem: QpProblem, tolerance: float) -> tuple[FloatArray | None, str, int]:
        """One Clarabel solve at ``tolerance``: (point or None, status, iterations)."""
        import cvxpy as cp

        try:
            z = cp.Variable(problem.n_variables)
            H = 0.5 * (problem.H + problem.H.T)
            objective = 0.5 * cp.quad_form(z, cp.psd_wrap(H)) + problem.f @ z
            constraints = []
            for bound, is_lower in ((problem.lb, True), (problem.ub, False)):
                idx = np.flatnonzero(np.isfinite(bound))
                if idx.size:
                    constraints.append(z[idx] >= bound[idx] if is_lower else z[idx] <= bound[idx])
            for bound, is_lower in ((problem.bl, True), (problem.bu, False)):
                idx = np.flatnonzero(np.isfinite(bound))
                if idx.size:
                    rows = problem.A[idx] @ z
                    constraints.append(rows >= bound[idx] if is_lower else rows <= bound[idx])
            qp = cp.Problem(cp.Minimize(objective), constraints)
            with warnings.catch_warnings():
                # an inaccurate status is reported in QpSolution.status and then polished
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                qp.solve(
                    solver=cp.CLARABEL,
                    tol_gap_abs=tolerance,
                    tol_gap_rel=tolerance,
                    tol_feas=tolerance,
                    max_iter=500,
                )
        except Exception as exc:  # never escape a controller
            return None, f"error: {type(exc).__name__}: {exc}", -1
        if qp.status not in ("optimal", "optimal_inaccurate") or z.value is None:
            return None, str(qp.status), -1
        iterations = int(getattr(qp.solver_stats, "num_iters", -1) or -1)
        return np.asarray(z.value, dtype=float), str(qp.status), iterations


def _polish(problem: QpProblem, x: FloatArray) -> tuple[FloatArray, int]:
    """Refine an interior-point solution on its active set (one KKT solve).

    The constraints within ``1e-7`` of a bound are taken as equalities and the
    equality-constrained QP is solved exactly; the refined point is kept only if it is
    feasible and its multipliers have the right signs (else ``x`` is returned unchanged).
    Returns the point and the size of the active set used (-1 if not refined).
    """
    n = problem.n_variables
    rows_val = problem.A @ x
    gap = 1e-7
    eye = np.eye(n)
    candidates = [
        (eye, x, problem.lb, -1.0),
        (eye, x, problem.ub, 1.0),
        (problem.A, rows_val, problem.bl, -1.0),
        (problem.A, rows_val, problem.bu, 1.0),
    ]
    C_parts, d_parts, signs = [], [], []
    for matrix, value, bound, side in candidates:
        idx = np.flatnonzero(
            np.isfinite(bound) & (np.abs(value - bound) <= gap * (1 + np.abs(bound)))
        )
        C_parts.append(matrix[idx])
        d_parts.append(bound[idx])
        signs.append(np.full(idx.size, side))
    C = np.vstack(C_parts)
    d = np.concatenate(d_parts)
    sign = np.concatenate(signs)
    k = C.shape[0]
    if k >= n + 1 or (k and np.linalg.matrix_rank(C) < k):
        return x, -1
    kkt = np.block([[problem.H, C.T], [C, np.zeros((k, k))]])
    try:
        sol = np.linalg.solve(kkt, np.concatenate([-problem.f, d]))
    except np.linalg.LinAlgError:
        return x, -1
    x_ref, lam = sol[:n], sol[n:]
    rows_ref = problem.A @ x_ref
    feasible = (
        np.all(x_ref >= problem.lb - 1e-9)
        and np.all(x_ref <= problem.ub + 1e-9)
        and np.all(rows_ref >= problem.bl - 1e-9)
        and np.all(rows_ref <= problem.bu + 1e-9)
    )
    # KKT of min 1/2 x'Hx + f'x: H x + f + C' lam = 0, lam >= 0 on upper, <= 0 on lower.
    scale = 1e-8 * (1 + float(np.max(np.abs(lam), initial=0.0)))
    if not feasible or np.any(sign * lam < -scale):
        return x, -1
    return x_ref, k


class SolverUnavailable(ValueError):
    """The QP backend named in a scenario is not installed."""


def make_solver(
    backend: str = "daqp", max_iterations: int = 1000, tolerance: float = 1e-9
) -> QPSolver:
    """Return a QP backend by name.

    Parameters
    ----------
    backend : str
        ``'daqp'``, ``'qpsolvers:<name>'`` or ``'cvxpy'``.
    max_iterations : int
        Iteration limit (DAQP ``iter_limit``; passed on to other backends where possible).
    tolerance : float
        Feasibility tolerance.

    Raises
    ------
    ValueError
        For an unknown backend name.
    SolverUnavailable
        When the backend's package (or the named qpsolvers solver) is not installed: a
        controller would otherwise fall back at every period without ever solving.
    """
    if backend == "daqp":
        return DaqpSolver(max_iterations, tolerance)
    if backend == "cvxpy":
        if importlib.util.find_spec("cvxpy") is None:
            raise SolverUnavailable(
                "solver.backend: 'cvxpy' needs the cvxpy package; install it with "
                "pip install 'auvdmpc[reference]'"
            )
        return CvxpyReference(min(tolerance, 1e-14))
    if backend.startswith("qpsolvers:"):
        name = backend.split(":", 1)[1]
        if importlib.util.find_spec("qpsolvers") is None:
            raise SolverUnavailable(
                f"solver.backend: {backend!r} needs the qpsolvers package; install it with "
                "pip install 'auvdmpc[reference]'"
            )
        import qpsolvers

        if name not in qpsolvers.available_solvers:
            raise SolverUnavailable(
                f"solver.backend: qpsolvers solver {name!r} is not installed here; "
                f"available: {sorted(qpsolvers.available_solvers)}"
            )
        return QpsolversSolver(name, max_iterations, tolerance)
    raise ValueError(f"backend: expected 'daqp', 'qpsolvers:<name>' or 'cvxpy', got {backend!r}")
