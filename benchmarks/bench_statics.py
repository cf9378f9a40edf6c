"""Statics per frame, and the motion step with force constraints against without (issue 15).

Run: OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_statics.py [--repeats N] [--steps K]

Table 1: median wall time of one `solve_statics` (equilibrium, reactions and the rigidity
check, sigma_min) on pyramid34 resting on its 15 ground vertices and on octet lattices of
~1k and ~10k actuators resting on their bottom layer; the unilateral contact model and
the derivative (one adjoint solve per row) on pyramid34.
Table 2: the first K steps of the formation S on pyramid34-forces, the same steps taken
without and with `--force-limits`, interleaved in one run: median step time of each.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from larkit.robots import get_robot
from larkit.statics import solve_statics, statics_jacobians


def _median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def table_statics(repeats: int) -> None:
    print(f"{'robot':<18}{'vertices':>9}{'actuators':>10}{'contacts':>9}{'what':>22}{'median ms':>11}")
    for name in ("pyramid34", "octet-5x4x2", "octet-7x7x8"):
        robot = get_robot(name)
        c = np.flatnonzero(robot.positions[:, 2] < 1e-9)
        cases = [
            ("solve_statics", lambda r=robot, c=c: solve_statics(r, r.positions, c)),
            ("without sigma", lambda r=robot, c=c: solve_statics(r, r.positions, c, sigma=False)),
        ]
        if name == "pyramid34":
            cases.append(
                ("unilateral", lambda r=robot, c=c: solve_statics(r, r.positions, c, contact_model="unilateral"))
            )
            s = solve_statics(robot, robot.positions, c)
            cases.append(("jacobians (all rows)", lambda r=robot, s=s: statics_jacobians(r, r.positions, s)))
        for what, fn in cases:
            ms = _median_ms(fn, repeats if robot.n_edges < 5000 else max(3, repeats // 5))
            print(f"{name:<18}{robot.n_vertices:>9}{robot.n_edges:>10}{len(c):>9}{what:>22}{ms:>11.2f}")


def table_step(steps: int) -> None:
    from larkit.kinematics import centre_of_mass
    from larkit.locomotion.controller import Controller, LocomotionOptions
    from larkit.locomotion.paths import resolve_path
    from larkit.locomotion.recovery import RecoveryState

    robot = get_robot("pyramid34-forces")
    pos = robot.positions.copy()
    path = resolve_path("s-curve", centre_of_mass(pos, robot.masses))
    ctl = {
        "without": Controller(robot, path, LocomotionOptions(), None),
        "with --force-limits": Controller(robot, path, LocomotionOptions(force_limits=True), None),
    }
    times: dict[str, list[float]] = {k: [] for k in ctl}
    t = 0.0
    for _ in range(steps):  # both controllers step from the same pose: the same work, side by side
        recs = {}
        for k, c in ctl.items():
            t0 = time.perf_counter()
            rec, _, stop = c.step(pos, t, 0, RecoveryState())
            times[k].append(time.perf_counter() - t0)
            recs[k] = (rec, stop)
        rec, stop = recs["with --force-limits"]
        if rec is None:
            print(f"stopped after {len(times['without'])} steps: {stop.reason if stop else '?'}")
            break
        pos, t = rec.positions, rec.time
    base = statistics.median(times["without"])
    print(f"{'pyramid34-forces step':<26}{'steps':>6}{'median ms':>11}{'ratio':>7}")
    for k, v in times.items():
        med = statistics.median(v)
        print(f"{k:<26}{len(v):>6}{1e3 * med:>11.1f}{med / base:>7.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=21)
    ap.add_argument("--steps", type=int, default=30)
    args = ap.parse_args()
    table_statics(args.repeats)
    print()
    table_step(args.steps)


if __name__ == "__main__":
    main()
