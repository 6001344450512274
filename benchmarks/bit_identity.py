"""Record or compare every logged array of a fixed set of runs, bit for bit.

Refactors that promise unchanged results are checked with this script, not by eye::

    python benchmarks/bit_identity.py record REF_DIR      # on the commit before the change
    python benchmarks/bit_identity.py compare REF_DIR     # on the changed tree

The set: schemes a, b and c over the paper scenario's full duration (600 s), with and
without collision avoidance, and every ``examples/faults/*.yaml`` (each with its own
duration and scheme); ``--navigation`` adds every ``examples/navigation/*.yaml``.
``--quick`` shortens the paper runs to 60 s. Wall-clock variables (``qp_time``,
``controller_time``) and timing attributes are left out: they differ between any two runs
(docs/results.md, "Determinism"). The ``scenario`` attribute may gain a section added
since the reference if that section is at its default (``same_scenario``). Everything
else - every data variable, every coordinate and every other attribute - must be equal to
the bit (NaNs in the same places).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

import auvdmpc
from auvdmpc.config.loader import scenario_to_dict, with_overrides

WALL_TIME_VARIABLES = frozenset({"qp_time", "controller_time"})
WALL_TIME_ATTRIBUTES = frozenset(
    {"wall_time", "plant_time", "observer_time", "logging_time", "auvdmpc_version"}
)
FAULT_DIR = Path(__file__).resolve().parent.parent / "examples" / "faults"
NAVIGATION_DIR = FAULT_DIR.parent / "navigation"


def cases(
    quick: bool, form: str | None = None, navigation: bool = False
) -> list[tuple[str, auvdmpc.Scenario, dict[str, object]]]:
    """(name, scenario, simulate() overrides) of every compared run; ``form`` sets
    ``outer.collision.form`` of every scenario (a reference recorded before the default
    changed to ``robust`` is compared with ``--form midpoint``); ``navigation`` adds the
    navigation examples."""
    pin = {} if form is None else {"outer.collision.form": form}
    paper = with_overrides(auvdmpc.builtin_scenario("paper"), pin)
    duration = 60.0 if quick else None
    out: list[tuple[str, auvdmpc.Scenario, dict[str, object]]] = []
    for scheme in ("a", "b", "c"):
        for collision in (True, False):
            name = f"paper-{scheme}-ca-{'on' if collision else 'off'}"
            out.append(
                (name, paper, {"scheme": scheme, "collision": collision, "duration": duration})
            )
    for path in sorted(FAULT_DIR.glob("*.yaml")):
        out.append((f"faults-{path.stem}", with_overrides(auvdmpc.load_scenario(path), pin), {}))
    for path in sorted(NAVIGATION_DIR.glob("*.yaml")) if navigation else ():
        scenario = with_overrides(auvdmpc.load_scenario(path), pin)
        out.append((f"navigation-{path.stem}", scenario, {}))
    return out


def arrays_of(run: auvdmpc.RunResult) -> dict[str, np.ndarray]:
    """Every compared array of a run, keyed by name (attributes as 0-d or 1-d arrays)."""
    ds = run.dataset
    out: dict[str, np.ndarray] = {}
    for name in list(ds.data_vars) + list(ds.coords):
        if name not in WALL_TIME_VARIABLES:
            out[f"var/{name}"] = np.asarray(ds[name].values)
    for key, value in ds.attrs.items():
        if key not in WALL_TIME_ATTRIBUTES:
            out[f"attr/{key}"] = np.asarray(value)
    return out


def equal(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit-for-bit equality (same dtype and shape; NaNs in the same places)."""
    if a.dtype != b.dtype or a.shape != b.shape:
        return False
    if a.dtype.kind in "fc":
        return a.tobytes() == b.tobytes()
    return bool(np.array_equal(a, b))


def same_scenario(reference: str, new: str) -> bool:
    """The ``scenario`` attributes (YAML echoes) agree, up to sections added since the
    reference that are at their default (a new, switched-off feature such as
    ``navigation``); everything else must be the same, value for value."""
    ref, now = yaml.safe_load(reference), yaml.safe_load(new)
    defaults = scenario_to_dict(auvdmpc.load_scenario("name: default"))
    added = [key for key in now if key not in ref]
    if any(now[key] != defaults.get(key) for key in added):
        return False
    return {key: value for key, value in now.items() if key not in added} == ref


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("record", "compare"))
    parser.add_argument("directory", type=Path)
    parser.add_argument("--quick", action="store_true", help="paper runs of 60 s")
    parser.add_argument("--only", default="", help="substring of the case names to run")
    parser.add_argument(
        "--form", choices=("robust", "midpoint", "paper"), help="outer.collision.form of every run"
    )
    parser.add_argument(
        "--navigation", action="store_true", help="also the examples/navigation/*.yaml runs"
    )
    args = parser.parse_args(argv)
    args.directory.mkdir(parents=True, exist_ok=True)
    failures = 0
    for name, scenario, overrides in cases(args.quick, args.form, args.navigation):
        if args.only not in name:
            continue
        kwargs = {k: v for k, v in overrides.items() if v is not None}
        run = auvdmpc.simulate(scenario, **kwargs)  # type: ignore[arg-type]
        arrays = arrays_of(run)
        path = args.directory / f"{name}.npz"
        if args.mode == "record":
            np.savez(path, **arrays)
            print(f"recorded {name}: {len(arrays)} arrays")
            continue
        with np.load(path, allow_pickle=False) as ref:
            missing = sorted(set(ref.files) ^ set(arrays))
            differing = [
                k
                for k in ref.files
                if k in arrays
                and not equal(ref[k], arrays[k])
                and not (k == "attr/scenario" and same_scenario(str(ref[k]), str(arrays[k])))
            ]
        ok = not missing and not differing
        failures += not ok
        status = "identical" if ok else f"DIFFERS {differing[:6]} missing/extra {missing[:6]}"
        print(f"{name}: {len(arrays)} arrays {status}")
    if args.mode == "compare":
        print("all identical" if failures == 0 else f"{failures} runs differ")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
