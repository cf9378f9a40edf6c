"""Every edge the planner tries, timed: where a plan's time goes (docs/planning.md).

Runs on the fork point's code too (``PYTHONPATH=<old>/src``), for before/after figures.
Wraps the search's edge primitive and prints one line an edge (start and end of the
centre of mass, the aim point, status, steps, seconds), then the totals by status.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/plan_edges.py octahedron wall-detour --time-budget 60
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import larkit.planning.search as search_mod
from larkit.kinematics import centre_of_mass
from larkit.planning import PlanOptions, SearchOptions, plan
from larkit.robots import get_robot
from larkit.scene import get_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robot")
    ap.add_argument("scene")
    ap.add_argument("--time-budget", type=float, default=60.0)
    ap.add_argument("--max-nodes", type=int, default=150)
    ap.add_argument("--weight", type=float, default=SearchOptions().weight)
    ap.add_argument("--heuristic", default="grid")
    args = ap.parse_args()
    robot = get_robot(args.robot)
    original = search_mod.drive
    count: Counter[str] = Counter()
    seconds: Counter[str] = Counter()

    def timed(ctl, pos, target, **kw):  # type: ignore[no-untyped-def]
        t0 = time.perf_counter()
        r = original(ctl, pos, target, **kw)
        dt = time.perf_counter() - t0
        c0 = centre_of_mass(pos, robot.masses)[:2]
        c1 = centre_of_mass(r.positions, robot.masses)[:2] if r.frames else c0
        count[r.status] += 1
        seconds[r.status] += dt
        print(
            f"({c0[0]:5.2f},{c0[1]:5.2f}) aim ({target[0]:5.2f},{target[1]:5.2f}) -> {r.status:<12} "
            f"{r.steps:3d} steps to ({c1[0]:5.2f},{c1[1]:5.2f}) {dt:6.2f} s {r.why[:70]}",
            flush=True,
        )
        return r

    search_mod.drive = timed  # type: ignore[assignment]
    extra = {}  # the fork point's code (before the grid heuristic) has no such option
    if "heuristic" in SearchOptions.__dataclass_fields__:
        extra["heuristic"] = args.heuristic
    so = SearchOptions(max_nodes=args.max_nodes, time_budget_s=args.time_budget, weight=args.weight, **extra)
    res = plan(robot, get_scene(args.scene), options=PlanOptions(search=so))
    s = res.search
    print(f"reached {res.reached} ({res.reason}), {s.nodes_expanded} expansions, {s.plan_time_s:.1f} s")
    for k in sorted(count):
        print(f"  {k:<12} {count[k]:4d} edges {seconds[k]:7.2f} s  ({seconds[k] / count[k]:.3f} s each)")


if __name__ == "__main__":
    main()
