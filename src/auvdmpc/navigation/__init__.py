"""Navigation of each AUV: sensor models and the navigation filter (docs/navigation.md).

Layer 1 (on-board): imports the vehicle model only, never the simulator or the scenario.
"""

from auvdmpc.navigation.filter import FilterSettings, NavigationFilter, initial_estimate
from auvdmpc.navigation.fleet import BOUND_SIGMAS_95, FleetNavigation, NavigationSettings
from auvdmpc.navigation.sensors import (
    AhrsSettings,
    DepthSettings,
    DvlSettings,
    FixSettings,
    SensorSchedule,
    SensorSuite,
    schedule,
)

__all__ = [
    "BOUND_SIGMAS_95",
    "AhrsSettings",
    "DepthSettings",
    "DvlSettings",
    "FilterSettings",
    "FixSettings",
    "FleetNavigation",
    "NavigationFilter",
    "NavigationSettings",
    "SensorSchedule",
    "SensorSuite",
    "initial_estimate",
    "schedule",
]
