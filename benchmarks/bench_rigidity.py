"""Rigidity analysis time against framework size (issue: 3,000 vertices within 5 s).

Run: .venv/bin/python benchmarks/bench_rigidity.py [--repeats N]
Prints one row per octet lattice: vertices, actuators, the path (dense SVD or sparse
shift-invert Lanczos), the median wall time of `rigidity.analyse`, and the log-log slope
of time against actuators.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from larkit import rigidity
from larkit.robots import get_robot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    sizes = ["pyramid34", "octet-3x3x3", "octet-4x4x4", "octet-6x6x6", "octet-7x7x7", "octet-9x9x9"]
    rows = []
    print(f"{'robot':<14}{'vertices':>9}{'actuators':>10}{'path':>8}{'rank':>7}{'median s':>10}")
    for name in sizes:
        robot = get_robot(name)
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            rep = rigidity.analyse(robot, generic=False)
            times.append(time.perf_counter() - t0)
        med = statistics.median(times)
        path = "dense" if 3 * robot.n_vertices <= rigidity.DENSE_LIMIT else "sparse"
        rows.append((robot.n_edges, med))
        print(f"{name:<14}{robot.n_vertices:>9}{robot.n_edges:>10}{path:>8}{rep.rank:>7}{med:>10.3f}")
    sparse = [
        (m, t) for (m, t), n in zip(rows, sizes, strict=True) if 3 * get_robot(n).n_vertices > rigidity.DENSE_LIMIT
    ]
    if len(sparse) >= 3:
        m, t = np.log([r[0] for r in sparse]), np.log([r[1] for r in sparse])
        print(f"log-log slope of time vs actuators (sparse path): {np.polyfit(m, t, 1)[0]:.2f}")


if __name__ == "__main__":
    main()
