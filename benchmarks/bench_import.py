"""Time of ``import larkit`` (``python -X importtime``), medians, for one or more interpreters side by side.

Usage: ``python benchmarks/bench_import.py [PYTHON ...] [--runs N]`` (default: this
interpreter, 15 runs). Give the interpreter of another checkout (e.g. the base commit's
``.venv/bin/python``) to compare: the runs alternate between them, so load on the
machine affects both alike. Also lists which heavy modules ``import larkit`` loads.
"""

from __future__ import annotations

import re
import statistics
import subprocess
import sys

HEAVY = ("numpy", "scipy", "matplotlib", "tqdm", "mujoco", "viser", "dask", "numba", "larkit.step", "larkit.trajectory")


def cumulative_us(python: str) -> int:
    err = subprocess.run([python, "-X", "importtime", "-c", "import larkit"], capture_output=True, text=True).stderr
    line = next(ln for ln in err.splitlines() if re.search(r"\|\s+larkit$", ln))
    return int(line.split("|")[1])


def loaded(python: str) -> list[str]:
    code = f"import sys, larkit; print(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    return subprocess.run([python, "-c", code], capture_output=True, text=True, check=True).stdout.split()


def main() -> None:
    args = sys.argv[1:]
    runs = 15
    if "--runs" in args:
        i = args.index("--runs")
        runs = int(args[i + 1])
        del args[i : i + 2]
    pythons = args or [sys.executable]
    times: dict[str, list[int]] = {p: [] for p in pythons}
    for _ in range(runs):
        for p in pythons:
            times[p].append(cumulative_us(p))
    print(f"{'median ms':>9}  {'min ms':>7}  interpreter; heavy modules loaded by `import larkit` ({runs} runs each)")
    for p in pythons:
        t = times[p]
        print(f"{statistics.median(t) / 1e3:9.1f}  {min(t) / 1e3:7.1f}  {p}; {' '.join(loaded(p)) or '-'}")


if __name__ == "__main__":
    main()
