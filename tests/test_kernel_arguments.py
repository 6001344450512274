"""The argument records of the compiled kernels name the kernels' own parameters.

The records are unpacked positionally into the calls (``kernel(*inputs, *record)``), so a
field out of order would pass the wrong array silently; these tests pin each record's
fields to the kernel's Python signature.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np
import pytest

from auvdmpc.mpc.core import FillArguments, PlanArguments, plans_from_decision, shift_and_hold
from auvdmpc.mpc.inner_loop import InnerPredictionData, _inner_prediction
from auvdmpc.mpc.outer_loop import OuterPredictionData, PlanUse, _outer_prediction
from auvdmpc.mpc.soft import SoftAssembly, assemble_soft


def parameters(kernel: Any) -> list[str]:
    return list(inspect.signature(kernel.py_func).parameters)


@pytest.mark.parametrize(
    ("record", "kernel", "leading"),
    [
        (OuterPredictionData, _outer_prediction, 9),
        (InnerPredictionData, _inner_prediction, 4),
        (FillArguments, _outer_prediction, 9 + len(OuterPredictionData._fields) - 8),
        (FillArguments, _inner_prediction, 4 + len(InnerPredictionData._fields) - 8),
        (PlanArguments, plans_from_decision, 4),
        (SoftAssembly, assemble_soft, 0),
    ],
)
def test_record_fields_are_the_kernels_trailing_parameters(
    record: Any, kernel: Any, leading: int
) -> None:
    names = parameters(kernel)
    # the call passes `leading` per-solve arguments by position, then the record
    assert list(record._fields) == names[leading:]


def test_plan_use_flags_are_distinct_bits() -> None:
    assert PlanUse.SHIFTED & PlanUse.JACOBIAN == 0
    assert int(PlanUse.SHIFTED | PlanUse.JACOBIAN) == 3


@pytest.mark.parametrize("steps", [0, 1, 3, 5, 8])
def test_shift_and_hold_against_the_index_formula(steps: int) -> None:
    plan = np.arange(5 * 4, dtype=float).reshape(5, 4)
    out = np.empty((5, 3))
    shift_and_hold(out, plan, steps)
    expected = np.array([plan[min(l + steps, 4), :3] for l in range(5)])
    np.testing.assert_array_equal(out, expected)
