"""Distributed dual-loop MPC of Section 3 (Zhang et al., 2023): Laguerre functions,
condensed predictions, the QP backends and the outer, inner and single-loop controllers."""

from auvdmpc.mpc.core import LoopMemory
from auvdmpc.mpc.inner_loop import InnerLoop, InnerResult
from auvdmpc.mpc.laguerre import (
    laguerre_basis,
    laguerre_block_basis,
    laguerre_network,
    laguerre_shift_matrix,
)
from auvdmpc.mpc.outer_loop import OuterLoop, OuterResult
from auvdmpc.mpc.prediction import (
    IncrementBasis,
    Prediction,
    integrator_chain_prediction,
    laguerre_increment_basis,
    lti_prediction,
    move_blocking_basis,
    single_loop_prediction,
)
from auvdmpc.mpc.qp import (
    CvxpyReference,
    DaqpSolver,
    LoopSlot,
    QpProblem,
    QpSolution,
    QPSolver,
    QpsolversSolver,
    QpStatus,
    SolveStats,
    make_solver,
)
from auvdmpc.mpc.settings import (
    CollisionSettings,
    InnerLoopSettings,
    LaguerreSettings,
    OuterLoopSettings,
    SingleLoopSettings,
    TerminalSettings,
)
from auvdmpc.mpc.single_loop import SingleLoop, SingleResult

__all__ = [
    "CollisionSettings",
    "CvxpyReference",
    "DaqpSolver",
    "IncrementBasis",
    "InnerLoop",
    "InnerLoopSettings",
    "InnerResult",
    "LaguerreSettings",
    "LoopMemory",
    "LoopSlot",
    "OuterLoop",
    "OuterLoopSettings",
    "OuterResult",
    "Prediction",
    "QPSolver",
    "QpProblem",
    "QpSolution",
    "QpStatus",
    "QpsolversSolver",
    "SingleLoop",
    "SingleLoopSettings",
    "SingleResult",
    "SolveStats",
    "TerminalSettings",
    "integrator_chain_prediction",
    "laguerre_basis",
    "laguerre_block_basis",
    "laguerre_increment_basis",
    "laguerre_network",
    "laguerre_shift_matrix",
    "lti_prediction",
    "make_solver",
    "move_blocking_basis",
    "single_loop_prediction",
]
