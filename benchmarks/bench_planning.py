"""Planning benchmark: success rate, plan time, rolls and path length over seeded scenes.

Scenes: every built-in kind (``larkit scenes``) but the closed box, each in ``--seeds``
variants whose start, goal and obstacles are shifted by seeded offsets (0.3 m), so
``--seeds 3`` gives 33 scenes across flat, slopes, a step, heightmaps (valley, bumps),
a wall to go round, a wall with a gap, a narrow passage, a thin wall and cylinders.
Each scene is planned by each search of ``--search`` (weighted A* and the PRT-like tree,
the same node and time budgets, one after the other in the same run) and, side by side, driven by
the waypoint follower on the straight line to the goal (the locomotion controller with
the same certified steps and obstacle constraints, stopping at the first infeasible step
or after ``--follower-steps``). Every planned trajectory is run through the independent
checker.

Rows are appended to ``--out`` (JSON lines) as they finish, so an interrupted run keeps
them. The table (medians over the successful plans) goes to stdout and, with
``--docs docs/planning.md``, between the markers of that file.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_planning.py --robots octahedron --seeds 3
    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_planning.py --quick   # 3 scenes, a minute or two
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from larkit.check import check_trajectory
from larkit.kinematics import centre_of_mass
from larkit.locomotion.contacts import contact_vertices
from larkit.planning import PlanOptions, SearchOptions, plan
from larkit.planning.output import _trajectory
from larkit.planning.planner import place_in_scene
from larkit.planning.primitives import drive, make_controller
from larkit.robots import get_robot
from larkit.scene import get_scene, list_scenes, scene_from_spec

BEGIN, END = "<!-- bench_planning:begin -->", "<!-- bench_planning:end -->"


def variant(name: str, seed: int):
    """A built-in scene with start, goal and obstacles shifted by seeded offsets (m)."""
    base = get_scene(name)
    if seed == 0:
        return base
    rng = np.random.default_rng(1000 * seed + sum(map(ord, name)))
    spec = json.loads(json.dumps(base.to_spec()))
    spec["start"] = (np.asarray(spec["start"]) + rng.uniform(-0.3, 0.3, 2)).tolist()
    spec["goal"] = (np.asarray(spec["goal"]) + rng.uniform(-0.3, 0.3, 2)).tolist()
    for o in spec.get("obstacles", []):
        shift = rng.uniform(-0.3, 0.3, 2)
        o["center"] = [o["center"][0] + shift[0], o["center"][1] + shift[1], *o["center"][2:]]
    spec["name"] = f"{name}#{seed}"
    return scene_from_spec(spec, spec["name"])


def follower(robot, scene, max_steps: int) -> dict:
    """The waypoint follower on the straight line to the goal (same steps, obstacles on)."""
    t0 = time.perf_counter()
    ctl = make_controller(robot, scene.terrain, scene.obstacles, PlanOptions().locomotion)
    pos = place_in_scene(robot, scene)
    steps = 0
    while True:  # one drive per roll, all toward the goal
        edge = drive(
            ctl, pos, scene.goal, goal=scene.goal, goal_tolerance=scene.goal_tolerance, max_steps=max_steps - steps
        )
        steps += edge.steps
        if edge.frames:
            pos = edge.frames[-1].positions
        if edge.status != "rolled" or steps >= max_steps:
            break
    reached = edge.status == "goal"
    d = float(np.hypot(*(centre_of_mass(pos, robot.masses)[:2] - scene.goal)))
    return {"reached": reached, "stop": edge.status, "distance_to_goal_m": d, "time_s": time.perf_counter() - t0}


def run_one(robot_name: str, scene, args, strategy: str = "astar") -> dict:
    robot = get_robot(robot_name)
    opts = PlanOptions(
        search=SearchOptions(
            max_nodes=args.max_nodes,
            time_budget_s=args.time_budget,
            max_edges=args.max_edges,
            seed=0,
            strategy=strategy,
        )
    )
    t0 = time.perf_counter()
    res = plan(robot, scene, options=opts)
    wall = time.perf_counter() - t0
    tmp = Path(args.tmp) / f"{robot_name}-{scene.name.replace('#', '_')}-{strategy}.npz"
    traj = _trajectory(res, tmp)
    report = check_trajectory(traj)
    straight = float(np.hypot(*(centre_of_mass(res.positions[0], robot.masses)[:2] - res.goal)))
    row = {
        "robot": robot_name,
        "search": strategy,
        "scene": scene.name,
        "kind": scene.name.split("#")[0],
        "reached": res.reached,
        "reason": res.reason,
        "plan_time_s": wall,
        "rolls": res.rolls,
        "steps": res.steps,
        "nodes_expanded": res.search.nodes_expanded,
        "edges_tried": res.search.edges_tried,
        "path_ratio": res.path_length / straight if straight > 0 else math.nan,
        "check_ok": report.ok,
        "n_contacts_end": int(contact_vertices(res.positions[-1], scene.terrain).size),
    }
    return row


def table(rows: list[dict]) -> str:
    """Per robot, scene kind and search, then per robot and search over all its scenes; and,
    where both searches ran on a scene, the paired comparison (plans reached by both)."""
    lines = [
        "| robot | kind | search | scenes | planner success | follower success | median plan time (s) | median rolls "
        "| median path / straight line | median edges tried | every plan checked ok |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        r.setdefault("search", "astar")  # rows written before the tree existed
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["robot"], r["kind"], r["search"]), []).append(r)
    for robot in sorted({r["robot"] for r in rows}):
        for s in sorted({r["search"] for r in rows if r["robot"] == robot}):
            groups[(robot, "all", s)] = [r for r in rows if r["robot"] == robot and r["search"] == s]
    for (robot, kind, s), rs in groups.items():
        ok = [r for r in rs if r["reached"]]

        def med(key: str, rs: list[dict] = ok) -> str:
            vals = [r[key] for r in rs if key in r]
            return f"{np.median(vals):.3g}" if vals else "-"

        fol = sum(r["follower"]["reached"] for r in rs)
        lines.append(
            f"| {robot} | {kind} | {s} | {len(rs)} | {len(ok)}/{len(rs)} | {fol}/{len(rs)} | {med('plan_time_s')} "
            f"| {med('rolls')} | {med('path_ratio')} | {med('edges_tried')} | {all(r['check_ok'] for r in rs)} |"
        )
    paired = _paired(rows)
    if paired:
        lines += ["", *paired]
    return "\n".join(lines)


def _paired(rows: list[dict]) -> list[str]:
    """A* against the tree on the scenes both ran: ratios of plan time, rolls and path
    length (tree / A*, medians over the scenes both reached) and who alone reached."""
    by: dict[tuple[str, str], dict[str, dict]] = {}
    for r in rows:
        by.setdefault((r["robot"], r["scene"]), {})[r["search"]] = r
    out = []
    for robot in sorted({k[0] for k in by}):
        pairs = [v for k, v in by.items() if k[0] == robot and {"astar", "tree"} <= v.keys()]
        if not pairs:
            continue
        both = [p for p in pairs if p["astar"]["reached"] and p["tree"]["reached"]]
        only_a = sum(p["astar"]["reached"] and not p["tree"]["reached"] for p in pairs)
        only_t = sum(p["tree"]["reached"] and not p["astar"]["reached"] for p in pairs)

        def ratio(key: str, both: list[dict] = both) -> str:
            if not both:
                return "-"
            return f"{np.median([p['tree'][key] / p['astar'][key] for p in both if p['astar'][key] > 0]):.3g}"

        if not out:
            out = [
                "| robot | scenes run by both | reached by both | A* only | tree only | median plan time tree / A* "
                "| median rolls tree / A* | median path tree / A* |",
                "|---|---|---|---|---|---|---|---|",
            ]
        out.append(
            f"| {robot} | {len(pairs)} | {len(both)} | {only_a} | {only_t} | {ratio('plan_time_s')} | {ratio('rolls')} "
            f"| {ratio('path_ratio')} |"
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="octahedron", help="comma-separated robot names")
    ap.add_argument("--kinds", default=None, help="comma-separated scene kinds (default: all but closed-box)")
    ap.add_argument("--search", default="astar,tree", help="comma-separated searches, run side by side per scene")
    ap.add_argument("--quick", action="store_true", help="a quick subset: flat, cylinders, wall-gap, one seed each")
    ap.add_argument("--seeds", type=int, default=3, help="variants per scene kind")
    ap.add_argument("--max-nodes", type=int, default=120)
    ap.add_argument("--time-budget", type=float, default=60.0, help="seconds per plan")
    ap.add_argument(
        "--max-edges", type=int, default=None, help="edges tried per plan (a budget independent of the load)"
    )
    ap.add_argument("--follower-steps", type=int, default=200)
    ap.add_argument("--out", default="out/bench_planning.jsonl")
    ap.add_argument("--tmp", default="out/bench_planning")
    ap.add_argument("--from-jsonl", nargs="*", help="only print the table of these result files")
    ap.add_argument("--docs", help="replace the table between the markers of this file")
    args = ap.parse_args()
    if args.from_jsonl:
        rows = [json.loads(line) for f in args.from_jsonl for line in Path(f).read_text().splitlines() if line]
    else:
        if args.quick:
            args.kinds, args.seeds = args.kinds or "flat,cylinders,wall-gap", 1
        kinds = args.kinds.split(",") if args.kinds else [n for n, _ in list_scenes() if n != "closed-box"]
        Path(args.tmp).mkdir(parents=True, exist_ok=True)
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        rows = []
        with open(args.out, "a") as fh:
            for robot in args.robots.split(","):
                for kind in kinds:
                    for seed in range(args.seeds):
                        scene = variant(kind, seed)
                        fol = follower(get_robot(robot), scene, args.follower_steps)
                        for strategy in args.search.split(","):
                            row = run_one(robot, scene, args, strategy) | {"follower": fol}
                            rows.append(row)
                            fh.write(json.dumps(row) + "\n")
                            fh.flush()
                            print(json.dumps(row), flush=True)
    text = table(rows)
    print(text)
    if args.docs:
        doc = Path(args.docs)
        body = doc.read_text()
        i, j = body.index(BEGIN), body.index(END)
        doc.write_text(body[: i + len(BEGIN)] + "\n" + text + "\n" + body[j:])


if __name__ == "__main__":
    main()
