"""Tutorial: run a scenario, plot the formation error, change a gain, compare.

A plain script in cells (``# %%``: runs as is, or cell by cell in Jupyter or VS Code)::

    python examples/tutorial.py

It takes about 10 s (two 60 s runs of four AUVs and a figure) and writes
``results/tutorial/``. ``AUVDMPC_TUTORIAL_DURATION`` shortens the runs (CI runs it with
10 s) and ``AUVDMPC_TUTORIAL_OUT`` moves the output. The documentation's "Getting started"
walks through the same steps.
"""

# %% 1. A scenario: the paper's (Section 4), scheme (a), one minute
import os
from pathlib import Path

import numpy as np

import auvdmpc
from auvdmpc import plots
from auvdmpc.config import with_overrides
from auvdmpc.metrics.run import position_errors

duration = float(os.environ.get("AUVDMPC_TUTORIAL_DURATION", "60"))
out = Path(os.environ.get("AUVDMPC_TUTORIAL_OUT", "results/tutorial"))

scenario = auvdmpc.builtin_scenario("paper")  # or auvdmpc.load_scenario("my.yaml")
print(f"{scenario.name}: {scenario.n_auv} AUVs, outer-loop input weight R = {scenario.outer.R}")
base = auvdmpc.simulate(scenario, scheme="a", duration=duration)
auvdmpc.write_run(base, out / "R_0.01")  # result.nc + metrics.json, as `auvdmpc run` writes

# %% 2. The formation error: from the result Dataset (xarray), and as a figure
ds = base.dataset
error = position_errors(ds)  # ||p_i - p_des,i|| per sample and AUV [m], shape (time, auv)
final = ds["time"].values[-1]
print(f"after {final:g} s the largest position error is {error[-1].max():.3f} m")
print(f"x of AUV 1 at the end: {float(ds['eta'].sel(auv=1, dof=0)[-1]):.2f} m")

# %% 3. Change a gain: a 100 times larger outer-loop input weight R (eq. 25), gentler moves
gentle = with_overrides(scenario, {"outer.R": [1.0] * 5})
slow = auvdmpc.simulate(gentle, scheme="a", duration=duration)
auvdmpc.write_run(slow, out / "R_1")

# %% 4. Compare: one panel per run, and the numbers of docs/metrics.md
figure = plots.formation_errors(
    {"R = 0.01 (paper)": ds, "R = 1": slow.dataset}, out / "formation_errors.png"
)
print(f"figure: {figure}")
for name, run in (("R = 0.01", base), ("R = 1", slow)):
    m = run.metrics
    late = position_errors(run.dataset)[len(run.dataset["time"]) // 2 :]
    print(
        f"{name}: RMS error over the last half {m['rms_formation_error_m']:.3f} m "
        f"(recomputed: {np.sqrt(np.mean(late**2)):.3f} m), settling {m['settling_time_s']}, "
        f"min pair distance {m['min_pair_distance_m']:.2f} m"
    )

# %% 5. Next: `auvdmpc report results/tutorial/R_0.01 results/tutorial/R_1 --out DIR` draws
# every figure that fits the two runs and a self-contained report.html, side by side.
