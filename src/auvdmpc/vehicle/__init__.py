"""The 5-DOF AUV model of eqs. (1)-(4): parameters, presets and model matrices."""

from auvdmpc.vehicle.model import (
    coriolis_matrix,
    damping_matrix,
    inertia_matrix,
    kinematics_matrix,
    restoring_forces,
)
from auvdmpc.vehicle.parameters import (
    PRESETS,
    VehicleParameters,
    preset,
    remus100,
    torpedo,
)

__all__ = [
    "PRESETS",
    "VehicleParameters",
    "coriolis_matrix",
    "damping_matrix",
    "inertia_matrix",
    "kinematics_matrix",
    "preset",
    "remus100",
    "restoring_forces",
    "torpedo",
]
