"""Node expansions of the planner by A* weight and heuristic on the wall scenes (seeded variants).

Expansion counts do not depend on the machine's speed (the time budget is set high), so
weights and heuristics are compared by them; the wall-clock time is printed beside.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/planning_weights.py --weights 1.5,2.5
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from larkit.planning import PlanOptions, SearchOptions, plan
from larkit.robots import get_robot

sys.path.insert(0, str(Path(__file__).parent))
from bench_planning import variant


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="octahedron")
    ap.add_argument("--kinds", default="thin-wall,wall-detour,wall-gap")
    ap.add_argument("--weights", default="1.5,2.5")
    ap.add_argument("--heuristic", default="grid")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--max-nodes", type=int, default=120)
    ap.add_argument("--inflate-factor", type=float, default=None, help="footprint inflation over the robot's size")
    args = ap.parse_args()
    robot = get_robot(args.robot)
    inflate = None
    if args.inflate_factor is not None:  # the robot's size as the planner takes it: its start footprint
        from larkit.planning.planner import place_in_scene
        from larkit.scene import get_scene

        start = place_in_scene(robot, get_scene("flat"))
        inflate = args.inflate_factor * float(np.ptp(start[:, :2], axis=0).max())
    head = ("kind", "seed", "weight", "reached", "expanded", "edges", "rolls", "time (s)")
    print("{:<14} {:>4} {:>6} {:>7} {:>8} {:>5} {:>5} {:>8}".format(*head))
    total: dict[float, int] = {}
    for w in (float(v) for v in args.weights.split(",")):
        for kind in args.kinds.split(","):
            for seed in range(args.seeds):
                so = SearchOptions(
                    max_nodes=args.max_nodes, time_budget_s=600.0, weight=w, heuristic=args.heuristic, inflate=inflate
                )
                t0 = time.perf_counter()
                r = plan(robot, variant(kind, seed), options=PlanOptions(search=so))
                s = r.search
                total[w] = total.get(w, 0) + s.nodes_expanded
                row = (kind, seed, w, r.reached, s.nodes_expanded, s.edges_tried, r.rolls, time.perf_counter() - t0)
                print("{:<14} {:>4} {:>6} {!s:>7} {:>8} {:>5} {:>5} {:>8.1f}".format(*row), flush=True)
    for w, n in total.items():
        print(f"weight {w}: {n} expansions in all")


if __name__ == "__main__":
    main()
