"""Morphing benchmarks (issue 6 and 9): iteration time, projection scaling, paper morphs, placement.

Run: ``.venv/bin/python benchmarks/bench_morph.py [--quick] [--skip-morphs]``. Prints tables:

1. one morph iteration with 10,000 target points on octet lattices (about 1,000 actuators is
   ``octet-3x3x4``, 996), split into projection + energy, metrics and the Algorithm 1 step,
   median of repeats at one configuration, then the median over consecutive iterations (wall
   and CPU), with the log-log slope of the time against the number of actuators;
2. projection time against the number of points (fixed mesh) and of faces (icospheres), with
   log-log slopes, for the ``brute``, ``prune`` and ``grid`` paths;
3. the two paper morphs (pyramid34 to the cube and to the L): wall time, and the final Chamfer
   and Hausdorff distances for the paper placement, the aligned placement (upright
   similarity ICP), and aligned plus kappa annealing (coarse to fine).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def median_time(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm up (imports, caches)
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def slope(x: list[float], y: list[float]) -> float:
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def bench_iteration(repeats: int) -> None:
    from larkit.morphing.morph import Morpher, MorphOptions
    from larkit.morphing.outer_mesh import outer_mesh
    from larkit.morphing.targets import load_target, place_target
    from larkit.robots import get_robot

    print("\n## One morph iteration, 10,000 target points (cube, paper placement), median of", repeats)
    head = f"{'robot':<14}{'actuators':>10}{'faces':>7}{'project+E ms':>14}{'metrics ms':>12}"
    print(head + f"{'step ms':>9}{'total ms':>10}{'consec ms':>11}{'consec cpu':>11}")
    sizes, totals = [], []
    for name in ("octet-2x2x2", "octet-3x3x3", "octet-3x3x4", "octet-4x4x4"):
        robot = get_robot(name)
        mesh = outer_mesh(robot.positions)
        q = place_target(load_target("cube", n_points=10_000), robot.positions)
        mo = Morpher(robot, q, mesh.faces, MorphOptions(), metrics=False)
        mo_m = Morpher(robot, q, mesh.faces, MorphOptions(), metrics=True)
        # a configuration a few iterations into the morph (not the symmetric start)
        pos = robot.positions.copy()
        for it in range(3):
            res = mo.step(pos, mo.evaluate(pos, it))
            pos = res.positions
        ev = mo.evaluate(pos, 3)
        t_eval = median_time(lambda: mo.evaluate(pos, 3), repeats)  # noqa: B023
        t_metrics = median_time(lambda: mo_m.evaluate(pos, 3), repeats) - t_eval  # noqa: B023
        t_step = median_time(lambda: mo.step(pos, ev), repeats)  # noqa: B023
        total = t_eval + t_step
        # consecutive iterations (each from the previous step's result), as in a morph: caches
        # keyed on the configuration (the broad phase's neighbour list) are exercised honestly
        walls, cpus, p = [], [], pos.copy()
        for it in range(3, 3 + repeats + 3):
            t0, c0 = time.perf_counter(), time.process_time()
            res = mo.step(p, mo.evaluate(p, it))
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
            if not res.ok:
                break
            p = res.positions
        sizes.append(robot.n_edges)
        totals.append(total)
        print(
            f"{name:<14}{robot.n_edges:>10}{mesh.n_faces:>7}{t_eval * 1e3:>14.1f}{t_metrics * 1e3:>12.1f}"
            f"{t_step * 1e3:>9.1f}{total * 1e3:>10.1f}{np.median(walls) * 1e3:>11.1f}{np.median(cpus) * 1e3:>11.1f}"
        )
    print(f"log-log slope of (project + energy + step) time against actuators: {slope(sizes, totals):.2f}")
    print("target (issue 9): <= 50 ms for ~1,000 actuators (octet-3x3x4), metrics excluded")


def bench_projection(repeats: int) -> None:
    import trimesh

    from larkit.morphing.outer_mesh import outer_mesh
    from larkit.morphing.projection import closest_points
    from larkit.morphing.targets import load_target, place_target
    from larkit.robots import get_robot

    methods = ("brute", "prune", "grid")
    print("\n## Projection time (ms) against the number of target points: octet-3x3x4 hull (264 faces)")
    robot = get_robot("octet-3x3x4")
    mesh = outer_mesh(robot.positions)
    print(f"{'points':>8}" + "".join(f"{m:>10}" for m in methods))
    ks = [1000, 3000, 10_000, 30_000]
    times: dict[str, list[float]] = {m: [] for m in methods}
    for k in ks:
        q = place_target(load_target("cube", n_points=k), robot.positions)
        row = f"{k:>8}"
        for m in methods:
            t = median_time(lambda: closest_points(q, robot.positions, mesh.faces, method=m), repeats)  # noqa: B023
            times[m].append(t)
            row += f"{t * 1e3:>10.1f}"
        print(row)
    print("log-log slope" + "".join(f"{slope(ks, times[m]):>10.2f}" for m in methods)[5:])

    print("\n## Projection time (ms) against the number of faces: 10,000 points near an icosphere")
    print(f"{'faces':>8}" + "".join(f"{m:>10}" for m in methods))
    rng = np.random.default_rng(0)
    u = rng.normal(size=(10_000, 3))
    q = u / np.linalg.norm(u, axis=1)[:, None] * (1 + 0.05 * rng.normal(size=(10_000, 1)))
    fs: list[int] = []
    times = {m: [] for m in methods}
    for sub in (1, 2, 3, 4):
        sph = trimesh.creation.icosphere(subdivisions=sub)
        fs.append(len(sph.faces))
        row = f"{len(sph.faces):>8}"
        for m in methods:
            if m == "brute" and len(sph.faces) > 2000:
                times[m].append(np.nan)
                row += f"{'-':>10}"
                continue
            t = median_time(lambda: closest_points(q, sph.vertices, sph.faces, method=m), max(1, repeats // 2))  # noqa: B023
            times[m].append(t)
            row += f"{t * 1e3:>10.1f}"
        print(row)
    line = "log-log slope"
    for m in methods:
        ok = [i for i, t in enumerate(times[m]) if np.isfinite(t)]
        line += f"{slope([fs[i] for i in ok], [times[m][i] for i in ok]):>10.2f}" if len(ok) >= 2 else f"{'-':>10}"
    print(line)


def bench_morphs(paper_only: bool = False) -> None:
    from larkit.morphing.morph import MorphOptions
    from larkit.morphing.rundir import run_morph
    from larkit.robots import get_robot

    robot = get_robot("pyramid34")
    # (label, placement, fixed scale, options)
    runs = [
        ("paper", "paper", None, MorphOptions()),
        ("paper, scaled", "paper", None, MorphOptions(scaled=True)),
        ("aligned", "aligned", None, MorphOptions()),
        ("aligned, scaled", "aligned", None, MorphOptions(scaled=True)),
        ("pose only, scaled", "aligned", 1.0, MorphOptions(scaled=True)),
        ("aligned, sc., anneal", "aligned", None, MorphOptions(scaled=True, kappa=1.0, kappa_final=0.01)),
    ]
    if paper_only:
        runs = runs[:1]
    print("\n## Paper morphs: pyramid34 (34 vertices, 108 actuators), 2,000 target points, default options")
    print(
        f"{'target':<9}{'method':<22}{'stop':<16}{'iters':>6}{'Chamfer m':>11}{'(start)':>9}{'Hausdorff m':>13}"
        f"{'(start)':>9}{'viol m':>9}{'wall s':>8}"
    )
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for target in ("cube", "l-shape"):
            for label, placement, scale, opts in runs:
                where = Path(tmp) / f"{target}-{label}"
                s = run_morph(robot, target, opts, where, placement=placement, scale=scale, figures=False)
                rows[(target, label)] = s
                print(
                    f"{target:<9}{label:<22}{s['stop_reason']:<16}{s['iterations']:>6}{s['chamfer_distance']:>11.4f}"
                    f"{s['chamfer_initial']:>9.3f}{s['hausdorff_distance']:>13.4f}{s['hausdorff_initial']:>9.3f}"
                    f"{s['max_constraint_violation']:>9.1e}{s['wall_time_s']:>8.1f}"
                )
    if paper_only:
        return
    print("\n## Improvement over the paper placement (final distances, same target points)")
    print(f"{'target':<9}{'method':<22}{'Chamfer':>10}{'Hausdorff':>11}{'target size':>13}")
    for target in ("cube", "l-shape"):
        base = rows[(target, "paper")]
        for label, _, _, _ in runs[1:]:
            s = rows[(target, label)]
            dc = 1 - s["chamfer_distance"] / base["chamfer_distance"]
            dh = 1 - s["hausdorff_distance"] / base["hausdorff_distance"]
            size = s["target_info"].get("similarity", {}).get("scale", 1.0)
            print(f"{target:<9}{label:<22}{dc:>+10.0%}{dh:>+11.0%}{size:>13.2f}")
    print(
        "(positive: smaller final distance than the paper run; 'target size' is the ICP's scale relative to the\n"
        " paper placement, which sizes the target's bounding diagonal to the robot's; 'pose only' keeps that size;\n"
        " 'scaled' is the per-vertex Gershgorin-scaled descent, 'anneal' kappa 1 -> 0.01 over 100 iterations)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--iteration-only", action="store_true", help="only the morph iteration table")
    ap.add_argument("--skip-morphs", action="store_true", help="skip the full paper morphs")
    ap.add_argument("--paper-only", action="store_true", help="of the morphs, only the paper placement runs")
    args = ap.parse_args()
    repeats = 3 if args.quick else 7
    bench_iteration(repeats)
    if args.iteration_only:
        return
    bench_projection(repeats)
    if not args.skip_morphs:
        bench_morphs(args.paper_only)


if __name__ == "__main__":
    main()
