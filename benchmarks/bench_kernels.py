"""Compiled kernels (issue 20): the numpy reference (LARKIT_JIT=0) and the kernels side by side.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_kernels.py [--skip-runs] [--skip-morph]``.

Prints, for each measure, the reference and the kernels measured in the same run
(interleaved where the measure repeats, so that the machine's load falls on both):

1. one Algorithm 1 step (``bench_step.py``'s task): pyramid34 and the 10,052-actuator
   octet-8x7x7, median wall and CPU ms of alternating repeats;
2. the paper's S with pyramid34 (``bench_locomotion.py``'s runs): formation, min-rate and
   sparse with recovery: steps, rolls, recoveries, the CoM error, median step ms, wall s;
3. the paper morph pyramid34 -> cube (paper placement): iterations, Chamfer, Hausdorff, wall s;
4. the start of a fresh process (import larkit.cli, build the task, the first step), wall s:
   with the reference, with the kernels and an empty numba cache (the first-ever run, which
   compiles), and with the kernels cached.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from larkit import kernels

HERE = Path(__file__).resolve().parent


def step_table(repeats: int) -> None:
    sys.path.insert(0, str(HERE))
    from bench_step import task, warm_configuration

    from larkit.objectives import MinRate
    from larkit.robots import get_robot, octet_lattice
    from larkit.step import next_config

    print("\n## One step: median of alternating repeats (ms)")
    head = ("robot", "m", "ref wall", "ref CPU", "jit wall", "jit CPU", "CPU ratio", "max |dx|")
    print(" ".join(f"{h:>{w}}" for h, w in zip(head, (14, 6, 9, 8, 9, 8, 9, 9), strict=True)))
    for robot, reps in ((get_robot("pyramid34"), repeats), (octet_lattice(8, 7, 7), max(5, repeats // 40))):
        A, b = task(robot)
        pos = warm_configuration(robot, A, b, 5, 0.1)
        tw: dict[bool, list[float]] = {False: [], True: []}
        tc: dict[bool, list[float]] = {False: [], True: []}
        xd = {}
        for flag in (False, True):  # warm-up (caches, compiled code loaded)
            with kernels.use_jit(flag):
                xd[flag] = next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b).x_dot
        for _ in range(reps):
            for flag in (False, True):
                with kernels.use_jit(flag):
                    t0, c0 = time.perf_counter(), time.process_time()
                    next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b)
                    tw[flag].append(time.perf_counter() - t0)
                    tc[flag].append(time.process_time() - c0)
        med = {k: (np.median(tw[k]) * 1e3, np.median(tc[k]) * 1e3) for k in tw}
        dx = float(np.max(np.abs(xd[True] - xd[False])))
        print(
            f"{robot.name:>14} {robot.n_edges:>6} {med[False][0]:>9.2f} {med[False][1]:>8.2f} {med[True][0]:>9.2f} "
            f"{med[True][1]:>8.2f} {med[False][1] / med[True][1]:>9.2f} {dx:>9.1e}",
            flush=True,
        )


def runs_table(base: Path, runs: list[tuple[str, bool]]) -> None:
    from larkit.locomotion.controller import LocomotionOptions
    from larkit.locomotion.paths import resolve_path
    from larkit.locomotion.rundir import run_locomotion
    from larkit.robots import get_robot

    robot = get_robot("pyramid34")
    print("\n## pyramid34 along the S (0.1 s steps, 0.2 m/s), reference then kernels")
    head = ("run", "jit", "done", "steps", "rolls", "recov", "rms m", "step ms", "wall s", "CPU s")
    print(" ".join(f"{h:>{w}}" for h, w in zip(head, (22, 4, 5, 6, 6, 6, 8, 8, 7, 7), strict=True)))
    for cost, recovery in runs:
        for flag in (False, True):
            with kernels.use_jit(flag):
                options = LocomotionOptions(speed=0.2, dt=0.1, cost=cost, recovery=recovery)
                out = base / f"{cost}-{recovery}-{int(flag)}"
                c0 = time.process_time()
                s = run_locomotion(robot, lambda com: resolve_path("s-curve", com), options, out, figures=False)
                cpu = time.process_time() - c0
            label = f"{cost} {'recovery' if recovery else 'paper'}"
            print(
                f"{label:>22} {int(flag):>4} {'yes' if s['completed'] else 'no':>5} {s['steps']:>6} {s['rolls']:>6} "
                f"{s['recoveries']:>6} {s['com_path_rms_error_m']:>8.5f} {s['step_time_median_ms']:>8.2f} "
                f"{s['wall_time_s']:>7.2f} {cpu:>7.2f}",
                flush=True,
            )


def morph_table(base: Path) -> None:
    from larkit.morphing.morph import MorphOptions
    from larkit.morphing.rundir import run_morph
    from larkit.robots import get_robot

    print("\n## Paper morph pyramid34 -> cube (paper placement), reference then kernels")
    head = ("jit", "iterations", "chamfer m", "hausdorff m", "violation", "wall s", "CPU s")
    print(" ".join(f"{h:>{w}}" for h, w in zip(head, (4, 10, 10, 11, 10, 7, 7), strict=True)))
    for flag in (False, True):
        with kernels.use_jit(flag):
            t0, c0 = time.perf_counter(), time.process_time()
            s = run_morph(get_robot("pyramid34"), "cube", MorphOptions(), base / f"morph-{int(flag)}", figures=False)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        print(
            f"{int(flag):>4} {s['iterations']:>10} {s['chamfer_distance']:>10.4f} {s['hausdorff_distance']:>11.4f} "
            f"{s['max_constraint_violation']:>10.1e} {wall:>7.2f} {cpu:>7.2f}",
            flush=True,
        )


START = """
import sys, time
t0 = time.perf_counter()
import larkit.cli
from larkit.kinematics import lengths
from larkit.objectives import Formation
from larkit.robots import get_robot
from larkit.step import next_config
sys.path.insert(0, {here!r})
from bench_step import task
robot = get_robot("pyramid34")
A, b = task(robot)
objective = Formation(float(lengths(robot.positions, robot.edges).mean()))
res = next_config(robot, robot.positions, objective, 0.1, A_eq=A, b_eq=b)
assert res.ok, res.message
print(time.perf_counter() - t0)
"""


def start_table(repeats: int) -> None:
    print("\n## A fresh process: import larkit.cli + the first pyramid34 step (s): median of", repeats)
    print(f"{'mode':>34} {'process wall s':>15} {'in-process s':>13}")
    code = START.format(here=str(HERE))
    with tempfile.TemporaryDirectory() as cache:
        modes = [("reference (LARKIT_JIT=0)", "0", None), ("kernels, first-ever (empty cache)", "1", "fresh")]
        modes.append(("kernels, cached", "1", cache))
        for label, jit, cdir in modes:
            walls, inner = [], []
            for r in range(repeats if cdir != "fresh" else max(1, repeats // 2)):
                env = dict(os.environ, LARKIT_JIT=jit, OPENBLAS_NUM_THREADS="1")
                if cdir == "fresh":
                    env["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(dir=cache, prefix=f"fresh{r}-")
                elif cdir is not None:
                    env["NUMBA_CACHE_DIR"] = cdir
                    if r == 0:  # fill the cache once
                        subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True)
                t0 = time.perf_counter()
                out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
                walls.append(time.perf_counter() - t0)
                inner.append(float(out.stdout.strip().splitlines()[-1]))
            print(f"{label:>34} {np.median(walls):>15.2f} {np.median(inner):>13.2f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--skip-runs", action="store_true")
    ap.add_argument("--skip-morph", action="store_true")
    ap.add_argument("--costs", default="formation,min-rate,sparse", help="S runs with recovery, comma-separated")
    ap.add_argument("--paper", action="store_true", help="also formation without recovery (the paper's run)")
    ap.add_argument("--start-repeats", type=int, default=5)
    args = ap.parse_args()
    if not kernels.available():
        raise SystemExit("numba is not installed")
    print(f"load average {os.getloadavg()[0]:.1f}; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    step_table(args.repeats)
    base = Path(tempfile.mkdtemp(prefix="bench-kernels-"))
    if not args.skip_runs:
        runs = [(c, True) for c in args.costs.split(",")] + ([("formation", False)] if args.paper else [])
        runs_table(base, runs)
    if not args.skip_morph:
        morph_table(base)
    start_table(args.start_repeats)
    print(f"\nload average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
