"""The speed benchmark of BENCHMARKS.md: ``python benchmarks/run.py [--quick] [--out FILE]``.

The same as ``auvdmpc bench`` (see :mod:`auvdmpc.experiments.bench`): every section in one
process, one table printed, the whole result written as JSON.
"""

from __future__ import annotations

import sys

from auvdmpc.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["bench", *sys.argv[1:]]))
