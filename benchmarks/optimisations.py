"""What each optimisation of BENCHMARKS.md gained, measured before and after on this machine.

``python benchmarks/optimisations.py --before REV`` exports revision ``REV`` of ``src/``
(``git archive``, read-only) to a temporary folder and runs the same measurements on it
and on the working tree, each in its own process:

* the plant: one controller period (50 RK4 steps of 0.01 s) of 4 AUVs;
* each observer: one period (50 steps) of one AUV;
* each controller (outer, inner; Laguerre and standard increments) on 300 states of a
  synthetic tracking run (the same states in both trees), median per solve, with the
  default DAQP backend;
* every observer of the paper fleet (4 AUVs x 3 kinds) over one period, as the simulator
  runs them (one ``ObserverBank`` call, or one ``run`` per observer in an older tree);
* the closed loop of scheme (a) on the paper scenario, 600 s: wall and CPU time, plant
  plus observers; scheme (b): wall time;
* grid fleets of 4 and 256 AUVs (scheme a, collision avoidance on, 30 s): controller
  time per vehicle and period.

On the working tree it also replays the controllers of a recorded paper run with three
solver set-ups (``whole``: the whole QP to DAQP; ``blocks``: the exact blocks, each to
DAQP; ``fast``: the blocks with the unconstrained check first), so the gain of the block
split and of the check can be read separately.
Medians of ``--repeats`` runs; the system load is printed (the machine may be shared).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

_MEASURE = r"""
import json, sys, time
import numpy as np
from auvdmpc.config import builtin_scenario
from auvdmpc.mpc import (DaqpSolver, InnerLoop, InnerLoopSettings, LaguerreSettings, OuterLoop,
                         OuterLoopSettings)
from auvdmpc.observers import make_observer
from auvdmpc.sim.build import build_setup
from auvdmpc.sim.closed_loop import run_closed_loop
from auvdmpc.sim.plant import Plant
from auvdmpc.vehicle import kinematics_matrix, torpedo

REPEATS = int(sys.argv[1])


def per_call(function, calls=2000):
    function()
    best = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        best.append((time.perf_counter() - start) / calls)
    return float(np.median(best))


def helix(t):
    w = 0.005 * np.pi
    return np.column_stack([30 * np.cos(w * t), 30 * np.sin(w * t), -0.05 * t - 3,
                            np.full(t.size, np.arctan2(0.05, 30 * w)), w * t + np.pi / 2])


out = {}
nominal = torpedo()
plant = Plant(nominal.scaled(0.8, 0.8, 0.8), nominal, disturbance_gain=1.0, dt=0.01)
rng = np.random.default_rng(0)
eta = rng.normal(size=(4, 5)) * [5, 5, 1, 0.05, 0.5]
nu = rng.normal(size=(4, 5)) * [0.5, 0.1, 0.1, 0.01, 0.05]
tau = rng.normal(size=(4, 5)) * [100, 50, 50, 2, 3]
buffers = [np.empty((50, 4, 5)) for _ in range(4)]
out["plant_period_us"] = 1e6 * per_call(
    lambda: plant.advance(eta, nu, tau, 0.0, 50, None, *buffers))
seq = rng.normal(size=(50, 5)) * 0.1
poses = rng.normal(size=(50, 5)) * 0.1
est = np.empty((50, 5))
for kind in ("fteso", "eso", "fteso68"):
    obs = make_observer(kind, nominal)
    out[f"observer_{kind}_period_us"] = 1e6 * per_call(
        lambda: obs.run(seq, tau[0], 0.01, eta_seq=poses, out=est))
# every observer of the paper fleet (4 AUVs x 3 kinds) over one period, as the simulator
# runs them: one ObserverBank call where the tree has it, else one run() per observer
fleet = [[make_observer(kind, nominal) for kind in ("fteso", "eso", "fteso68")]
         for _ in range(4)]
fleet_nu = rng.normal(size=(50, 4, 5)) * 0.1
fleet_eta = rng.normal(size=(50, 4, 5)) * 0.1
try:
    from auvdmpc.observers.bank import ObserverBank
except ImportError:
    fleet_est = np.empty((4, 3, 50, 5))

    def fleet_period():
        for v in range(4):
            for o, obs in enumerate(fleet[v]):
                obs.run(fleet_nu[:, v], tau[v], 0.01, eta_seq=fleet_eta[:, v],
                        out=fleet_est[v, o])
else:
    bank = ObserverBank(fleet)
    fleet_est = np.empty((3, 50, 4, 5))

    def fleet_period():
        bank.run(fleet_nu, fleet_eta, tau, 0.01, fleet_est)
out["observers_fleet_period_us"] = 1e6 * per_call(fleet_period)


def outer_states(settings, steps=300):
    ctrl = OuterLoop(settings, DaqpSolver())
    pose, v = np.array([35.0, 10.0, -5.0, 0.0, 1.5]), np.zeros(5)
    states = []
    for k in range(steps):
        t = (k + np.arange(1, settings.Np + 1)) * settings.Ts
        y_f = helix(t) + [0, 0, 6.5, 0, 0]
        nb = [(helix(t) + [0, -7.5, 0, 0, 0], np.array([0, 7.5, 6.5, 0, 0.0]), 1.0)]
        states.append((pose.copy(), v.copy(), y_f, nb))
        v = ctrl.solve(pose, v, y_f, nb).v_cmd
        pose = pose + settings.Ts * kinematics_matrix(pose) @ v
    return states


def inner_states(settings, steps=300):
    ctrl = InnerLoop(settings, nominal, DaqpSolver())
    velocity, force = np.zeros(5), np.zeros(5)
    disturbance = np.array([5.0, -2.0, 3.0, 0.1, 0.2])
    states = []
    for k in range(steps):
        t = (k + np.arange(1, settings.Np + 1)) * settings.Ts
        ref = np.column_stack([1 + 0.3 * np.sin(0.05 * t), 0.1 * np.sin(0.1 * t),
                               0.05 + 0 * t, 0 * t, 0.05 + 0 * t])
        states.append((velocity.copy(), force.copy(), disturbance, ref))
        force = ctrl.solve(velocity, force, disturbance, ref).tau
        velocity = velocity + 0.5 * (force - 100 * velocity) / nominal.inertia_diagonal
    return states


def per_solve(make, states):
    medians = []
    for _ in range(REPEATS):
        ctrl = make()
        times = []
        for args in states:
            start = time.perf_counter()
            ctrl.solve(*args)
            times.append(time.perf_counter() - start)
        medians.append(np.median(times[10:]))
    return 1e6 * float(np.median(medians))


for label, lag in (("laguerre", LaguerreSettings()), ("standard", None)):
    so = OuterLoopSettings(laguerre=lag)
    out[f"outer_{label}_solve_us"] = per_solve(
        lambda: OuterLoop(so, DaqpSolver()), outer_states(so))
    si = InnerLoopSettings(laguerre=lag)
    out[f"inner_{label}_solve_us"] = per_solve(
        lambda: InnerLoop(si, nominal, DaqpSolver()), inner_states(si))

paper = builtin_scenario("paper")


def scenario(duration):
    return type(paper).model_validate({**paper.model_dump(), "duration": duration})


run_closed_loop(build_setup(scenario(5.0)))
walls, cpus, plant_obs = [], [], []
for _ in range(REPEATS):
    setup = build_setup(scenario(600.0))
    cpu = time.thread_time()
    logs = run_closed_loop(setup)
    cpus.append(time.thread_time() - cpu)
    walls.append(logs.wall_time)
    plant_obs.append(logs.plant_time + logs.observer_time)
out["closed_loop_a_wall_s"] = float(np.median(walls))
out["closed_loop_a_cpu_s"] = float(np.median(cpus))
out["closed_loop_a_plant_obs_s"] = float(np.median(plant_obs))
scheme_b = type(paper).model_validate({**paper.model_dump(), "scheme": "b", "duration": 600.0})
run_closed_loop(build_setup(type(paper).model_validate({**scheme_b.model_dump(), "duration": 5.0})))
out["closed_loop_b_wall_s"] = float(np.median(
    [run_closed_loop(build_setup(scheme_b)).wall_time for _ in range(REPEATS)]))

from auvdmpc.experiments.bench import grid_scenario

for n_auv in (4, 256):  # scheme (a), collision avoidance on, 30 s
    run_closed_loop(build_setup(grid_scenario(n_auv, 2.0)))
    per_vehicle = []
    for _ in range(REPEATS):
        logs = run_closed_loop(build_setup(grid_scenario(n_auv, 30.0)))
        per_vehicle.append(1e6 * logs.controller_time / (n_auv * logs.periods_done))
    out[f"grid{n_auv}_ctrl_us_per_vehicle"] = float(np.median(per_vehicle))
print(json.dumps(out))
"""

_REPLAY = r"""
import json, sys
import numpy as np
from auvdmpc.experiments import bench

REPEATS = int(sys.argv[1])
out = {}
for scheme in ("a", "b"):
    scenario = bench.paper_scenario(scheme, 600.0)
    calls = bench.record_controller_inputs(scenario, 200)
    for label in ("whole", "blocks", "fast"):
        medians = []
        for _ in range(REPEATS):
            run = bench.replay(scenario, scheme, calls, label)
            medians.append({name: float(np.median(v)) for name, v in run["per_solve_s"].items()})
        out[f"{scheme} {label}"] = {
            name: 1e6 * float(np.median([m[name] for m in medians])) for name in medians[0]
        }
print(json.dumps(out))
"""


def _run(code: str, source: Path | None, repeats: int) -> dict[str, object]:
    env = dict(os.environ)
    if source is not None:
        env["PYTHONPATH"] = str(source)
    proc = subprocess.run(
        [sys.executable, "-c", code, str(repeats)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr.strip().splitlines()[-1])
    result: dict[str, object] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", required=True, help="git revision to compare with")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    root = Path(__file__).resolve().parent.parent
    print(f"load before: {os.getloadavg()}")
    with tempfile.TemporaryDirectory(prefix="auvdmpc-before-") as folder:
        archive = subprocess.run(
            ["git", "-C", str(root), "archive", args.before, "src"],
            capture_output=True,
            check=True,
        )
        subprocess.run(["tar", "-x", "-C", folder], input=archive.stdout, check=True)
        # first run of the old tree compiles its kernels into its own __pycache__
        before = _run(_MEASURE, Path(folder) / "src", args.repeats)
    after = _run(_MEASURE, None, args.repeats)
    print(f"{'measurement':32s} {'before':>10} {'after':>10} {'gain':>7}")
    for key, old in before.items():
        new = after[key]
        assert isinstance(old, float) and isinstance(new, float)
        print(f"{key:32s} {old:10.3f} {new:10.3f} {old / new:6.1f}x")
    replay = _run(_REPLAY, None, args.repeats)
    print("per solve [us], recorded paper states (200 periods, 4 AUVs)")
    for key, loops in replay.items():
        assert isinstance(loops, dict)
        print(f"  {key:16s} " + "  ".join(f"{name} {value:7.1f}" for name, value in loops.items()))
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
