"""Read-only views shared by the controllers (basis, block solver, fallbacks, QP)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from auvdmpc.mpc.blocks import BlockSolver
from auvdmpc.mpc.prediction import IncrementBasis
from auvdmpc.mpc.qp import QpProblem


class ControllerViews:
    """Inspection properties of a controller.

    The controller sets ``_basis``, ``_blocks``, ``_fallbacks``, ``_last_problem`` and
    ``_last_inputs``; a split-QP controller provides ``_full_problem(*inputs)``, which
    rebuilds the whole QP of a solve from its inputs (only when someone asks for it, off
    the hot path), one that builds the whole QP anyway sets ``_last_problem`` itself and
    leaves ``_last_inputs`` None.
    """

    _basis: IncrementBasis
    _blocks: BlockSolver | None
    _fallbacks: int
    _last_problem: QpProblem | None
    _last_inputs: tuple[Any, ...] | None
    _full_problem: Callable[..., tuple[QpProblem, Any]]

    @property
    def n_parameters(self) -> int:
        """Decision variables of the QP without slack: 5 Nc, or sum M_p (Laguerre)."""
        return self._basis.n_parameters

    @property
    def basis(self) -> IncrementBasis:
        """The increment basis (standard or Laguerre)."""
        return self._basis

    @property
    def blocks(self) -> BlockSolver | None:
        """The block solver of the split QP (DAQP backend), None when the whole QP goes to
        the backend; it counts its calls and their wall time."""
        return self._blocks

    @property
    def fallbacks(self) -> int:
        """Number of solves since construction/reset that used a fallback."""
        return self._fallbacks

    @property
    def last_problem(self) -> QpProblem | None:
        """The whole QP of the last solve (built on first access), for inspection and
        reference solvers; a fresh copy that later solves do not change."""
        if self._last_problem is None and self._last_inputs is not None:
            self._last_problem = self._full_problem(*self._last_inputs)[0]
        return self._last_problem
