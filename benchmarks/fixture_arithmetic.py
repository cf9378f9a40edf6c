"""How far the fixture runs move with the BLAS kernel alone: why a fixture holds one record per
arithmetic (``tests/fixtures/make_trajectory_fixtures.py``). With ``OPENBLAS_CORETYPE`` unset on an
AVX-512 CPU the runs give the first records' bits; with Haswell, the second's.

Runs each case of ``tests/fixtures/trajectories.json`` through the in-memory API twice, in
fresh processes with one BLAS thread, side by side: with OpenBLAS's own choice of kernel for
this CPU (``OPENBLAS_CORETYPE`` unset; this workplace sets it to Haswell for every process)
and with ``OPENBLAS_CORETYPE=Haswell`` (AVX2 kernels, on any x86-64 CPU that has them).
Prints, per case, whether the positions are bit-identical and, if not, the largest
difference and the first frame that differs::

    .venv/bin/python benchmarks/fixture_arithmetic.py [CASE ...]
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

DUMP = """
import sys
sys.path[:0] = [sys.argv[3] + "/tests", sys.argv[3] + "/tests/fixtures"]
import numpy as np, larkit
from test_fixtures import KWARGS
robot, kw = KWARGS[sys.argv[1]]
run = (larkit.morph if "target" in kw else larkit.locomote)(robot, **kw)
np.save(sys.argv[2], np.asarray(run.trajectory.positions))
"""


def positions(case: str, coretype: str | None, out: Path) -> np.ndarray:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"} | {"OPENBLAS_NUM_THREADS": "1"}
    if coretype:
        env["OPENBLAS_CORETYPE"] = coretype
    subprocess.run([sys.executable, "-c", DUMP, case, str(out), str(ROOT)], env=env, check=True, timeout=900)
    return np.load(out)


def main(cases: list[str]) -> int:
    sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "tests" / "fixtures")]
    from make_trajectory_fixtures import CASES, machine_label

    names = cases or list(CASES)
    print(f"this machine: {machine_label()}")
    print("| case | own kernels vs OPENBLAS_CORETYPE=Haswell | largest |diff| (m) | first frame that differs |")
    print("|---|---|---|---|")
    moved = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            a = positions(name, None, Path(tmp) / "own.npy")
            b = positions(name, "Haswell", Path(tmp) / "haswell.npy")
            if a.shape != b.shape:
                print(f"| {name} | frame counts differ ({len(a)} vs {len(b)}) | – | – |")
                moved += 1
                continue
            same = np.array_equal(a, b)
            moved += not same
            first = next((i for i in range(len(a)) if not np.array_equal(a[i], b[i])), None)
            print(f"| {name} | {'bit-identical' if same else 'differ'} | {np.abs(a - b).max():.3g} | {first} |")
    print(f"{moved} of {len(names)} cases move with the BLAS kernel alone")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
