"""``larkit plan ROBOT --scene SCENE``: plan to a goal over terrain and around obstacles;
``larkit scenes``: list the built-in scenes.

Exit status: 0 the goal was reached (and the trajectory passed the independent check);
1 it was not (unreachable, or the node or time budget spent), or the check failed; 2 bad
input; 130 interrupted (the best partial plan found so far is written).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path

from ..errors import InputError
from ..tolerances import TOL
from .cmd_locomote import add_force_limit_flags


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plan",
        help="plan a certified motion to a goal over terrain and around obstacles (roll-graph search)",
        description="Weighted A* over the roll graph; every edge is Algorithm 1 steps and a roll, certified. Writes "
        "DIR/trajectory.npz, DIR/plan.json, DIR/plan.png and DIR/summary.json.",
    )
    p.add_argument("robot", help="a built-in robot name or a robot JSON file")
    p.add_argument("--scene", required=True, help="a built-in scene (see `larkit scenes`) or a scene JSON file")
    p.add_argument("--goal", metavar="X,Y", help="goal of the centre of mass, m (default: the scene's)")
    p.add_argument("--out", metavar="DIR", help="run directory (default plan-ROBOT-SCENE)")
    p.add_argument("--max-nodes", type=int, default=200, help="node expansions before giving up (default 200)")
    p.add_argument("--time-budget", type=float, default=math.inf, metavar="S", help="seconds before giving up")
    p.add_argument("--max-edges", type=int, default=None, help="edges tried (certified drives) before giving up")
    p.add_argument("--weight", type=float, default=2.5, help="A* weight w >= 1 of f = g + w h (default 2.5)")
    p.add_argument(
        "--heuristic",
        choices=("grid", "euclidean"),
        default="grid",
        help="cost-to-go h: grid distance round the obstacles (default) or the straight line",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the edge order and the tree's samples (default 0)")
    p.add_argument(
        "--min-sigma",
        type=float,
        metavar="S",
        default=TOL.sound_sigma,
        help="sound guard: every step and landing keeps sigma_min(H = [R; C]) and the robot's own rigidity at or "
        f"above S (default {TOL.sound_sigma:g}, docs/soundness.md); 0: off",
    )
    p.add_argument(
        "--search",
        default="astar",
        help="astar (weighted A*) or tree (a PRT-like random tree); default astar, by measurement (docs/planning.md)",
    )
    add_force_limit_flags(p)
    p.add_argument("--quiet", action="store_true", help="no report on stdout")
    p.set_defaults(func=run_plan)
    q = sub.add_parser("scenes", help="list the built-in planning scenes")
    q.set_defaults(func=run_scenes)


def _goal(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    parts = text.split(",")
    try:
        x, y = (float(v) for v in parts)
    except ValueError:
        raise InputError(f"--goal: expected X,Y (two numbers, m), got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputError(f"--goal: must be finite, got {text!r}")
    return x, y


def run_plan(args: argparse.Namespace) -> int:
    from ..guards import resolve_min_sigma
    from ..planning import PlanOptions, SearchOptions, plan
    from ..planning.output import write_plan
    from ..robot_io import resolve_robot
    from ..scene import resolve_scene

    robot = resolve_robot(args.robot)
    scene = resolve_scene(args.scene)
    goal = _goal(args.goal)
    if args.max_nodes < 1:
        raise InputError(f"--max-nodes: must be a positive integer, got {args.max_nodes}")
    if args.max_edges is not None and args.max_edges < 1:
        raise InputError(f"--max-edges: must be a positive integer, got {args.max_edges}")
    if not args.time_budget > 0:
        raise InputError(f"--time-budget: must be > 0 s, got {args.time_budget}")
    if not (math.isfinite(args.weight) and args.weight >= 1):
        raise InputError(f"--weight: must be a number >= 1, got {args.weight}")
    min_sigma = resolve_min_sigma(args.min_sigma, "--min-sigma")
    from ..planning.planner import STRATEGIES

    if args.search not in STRATEGIES:
        raise InputError(f"--search: expected one of {', '.join(STRATEGIES)}, got {args.search!r}")
    opts = PlanOptions(
        search=SearchOptions(
            weight=args.weight,
            max_nodes=args.max_nodes,
            time_budget_s=args.time_budget,
            max_edges=args.max_edges,
            seed=args.seed,
            heuristic=args.heuristic,
            strategy=args.search,
        ),
        locomotion=replace(PlanOptions().locomotion, min_sigma=min_sigma),
        force_limits=args.force_limits,
    )
    out = Path(args.out or f"plan-{robot.name}-{scene.name}".replace("/", "_"))
    result = plan(robot, scene, goal=goal, options=opts)
    summary = write_plan(result, out)
    if not args.quiet:
        keys = ("reached", "reason", "distance_to_goal_m", "rolls", "steps", "nodes_expanded", "plan_time_s")
        print(
            json.dumps(
                {k: summary[k] for k in keys} | {"max_constraint_violation": summary["max_constraint_violation"]}
            )
        )
        print(f"wrote {out}/trajectory.npz, plan.json, plan.png, summary.json")
    if result.reason == "interrupted":
        return 130
    return 0 if summary["reached"] and summary["check_ok"] else 1


def run_scenes(args: argparse.Namespace) -> int:
    from ..scene import list_scenes

    for name, desc in list_scenes():
        print(f"{name:16s} {desc}")
    return 0
