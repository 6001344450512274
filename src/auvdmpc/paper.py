"""Numbers printed in Zhang et al. (2023) that auvdmpc compares its own against.

They are never used to compute anything: the report and ``auvdmpc bench`` show them beside
what this machine measured.
"""

from __future__ import annotations

from types import MappingProxyType

#: The paper's MATLAB run times of schemes (a), (b), (c) for 600 s of simulated time
#: (Table 2) [s].
PAPER_RUN_TIME_S = MappingProxyType({"a": 11.75, "b": 57.91, "c": 43.62})

#: Simulated time of the runs of Table 2 (Section 4) [s].
PAPER_RUN_DURATION_S = 600.0
