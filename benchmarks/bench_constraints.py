"""Benchmark: every constraint with its gradient, broad phase against all pairs.

Run: ``.venv/bin/python benchmarks/bench_constraints.py [--repeats 5] [--quick]``.

For pyramid34 and octet lattices of about 1,000, 5,000 and 10,000 actuators (996, 4,704,
9,856), in a perturbed configuration (5 cm normal noise on every vertex), it times (median of
repeats, CPU time of this process):

* ``evaluate``: ``evaluate_constraints`` with every constraint (lengths, clearance,
  ground, joint angles at 0.2 rad) and the sparse Jacobian, keeping ``g < within``
  (``--within``, 0.25 m by default) as the motion step does;
* ``clear bp`` / ``clear all``: the clearance block alone, broad phase against every
  pair computed exactly then filtered (all pairs only up to ~5,000 actuators), with the
  check that both keep the same constraints;
* ``certify``: ``certify_motion`` of a 1 cm random step;

and prints the log-log slope of time against the number of actuators. Times are CPU
seconds of this process (``--wall`` for wall clock), so that other jobs on a shared
machine disturb them less.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from larkit.constraints import ConstraintOptions, evaluate_constraints
from larkit.constraints.clearance import clearance_block
from larkit.constraints.sweep import certify_motion
from larkit.robots import get_robot

ROBOTS = ["pyramid34", "octet-4x3x3", "octet-6x6x5", "octet-8x8x6"]
ALL_PAIRS_MAX = 5_000


CLOCK = time.process_time  # CPU time of this process: robust to other jobs on a shared machine


def median_time(fn, repeats: int) -> float:
    fn()  # warm up
    times = []
    for _ in range(repeats):
        t = CLOCK()
        fn()
        times.append(CLOCK() - t)
    return statistics.median(times)


def slope(x: list[float], y: list[float]) -> float:
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="skip the 10,000-actuator lattice")
    ap.add_argument("--within", type=float, default=0.25, help="keep constraints with g < within (m)")
    ap.add_argument("--wall", action="store_true", help="time wall clock instead of process CPU time")
    args = ap.parse_args()
    if args.wall:
        global CLOCK
        CLOCK = time.perf_counter
    names = ROBOTS[:-1] if args.quick else ROBOTS
    rng = np.random.default_rng(0)
    rows = []
    opts = ConstraintOptions(min_angle=0.2)
    print(
        f"{'robot':<13}{'actuators':>10}{'rows':>9}{'evaluate':>11}{'clear bp':>11}{'clear all':>11}"
        f"{'speed-up':>10}{'certify':>10}  same"
    )
    for name in names:
        robot = get_robot(name)
        pos = robot.positions + 0.05 * rng.normal(size=robot.positions.shape)
        pos[:, 2] += 0.1 - pos[:, 2].min()
        m = robot.n_edges
        cs = evaluate_constraints(robot, pos, opts, within=args.within)
        t_eval = median_time(lambda: evaluate_constraints(robot, pos, opts, within=args.within), args.repeats)  # noqa: B023
        d = robot.limits.diameter
        t_bp = median_time(lambda: clearance_block(pos, robot.edges, d, args.within), args.repeats)  # noqa: B023
        t_all, same = float("nan"), "-"
        if m <= ALL_PAIRS_MAX:
            fast = clearance_block(pos, robot.edges, d, args.within)
            slow = clearance_block(pos, robot.edges, d, args.within, broadphase=False)
            same = (
                "yes"
                if {tuple(r) for r in fast.members.tolist()} == {tuple(r) for r in slow.members.tolist()}
                else "NO"
            )
            reps = max(1, min(args.repeats, 3))
            t_all = median_time(lambda: clearance_block(pos, robot.edges, d, args.within, broadphase=False), reps)  # noqa: B023
        step = pos + 0.01 * rng.normal(size=pos.shape)
        t_cert = median_time(lambda: certify_motion(robot, pos, step, opts), args.repeats)  # noqa: B023
        rows.append((m, t_eval, t_bp, t_all, t_cert))
        up = f"{t_all / t_bp:.0f}x" if np.isfinite(t_all) else "-"
        all_s = f"{t_all * 1e3:.1f}" if np.isfinite(t_all) else "-"
        print(
            f"{name:<13}{m:>10,}{len(cs):>9,}{t_eval * 1e3:>9.1f}ms{t_bp * 1e3:>9.1f}ms{all_s:>9}ms"
            f"{up:>10}{t_cert * 1e3:>8.1f}ms  {same}"
        )
    big = [r for r in rows if r[0] >= 900]
    if len(big) >= 2:
        ms = [r[0] for r in big]
        print(
            f"log-log slope over {ms[0]:,}..{ms[-1]:,} actuators: evaluate {slope(ms, [r[1] for r in big]):.2f}, "
            f"clearance broad phase {slope(ms, [r[2] for r in big]):.2f}, certify {slope(ms, [r[4] for r in big]):.2f}"
        )
        allp = [r for r in big if np.isfinite(r[3])]
        if len(allp) >= 2:
            print(f"  all pairs {slope([r[0] for r in allp], [r[3] for r in allp]):.2f}")


if __name__ == "__main__":
    main()
