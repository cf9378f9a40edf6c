"""Why a lattice robot did not roll, measured: one planner edge toward +x on flat ground,
with every contact held (the paper's controller) and with the trailing contacts free to lift.

Prints, for each: the edge's status and steps, the centre of mass's distance short of the
support polygon's leading edge at the last frame, the longest actuator against its limit,
and how many of the starting contacts are off the ground (docs/planning.md).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/lattice_tip.py [--robot octet-2x2x1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from larkit.kinematics import centre_of_mass, lengths
from larkit.locomotion.contacts import contact_vertices, height_above_ground, support_polygon
from larkit.planning import PlanOptions
from larkit.planning.planner import place_in_scene
from larkit.planning.primitives import drive, make_controller
from larkit.robots import get_robot
from larkit.scene import get_scene
from larkit.tolerances import TOL


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="octet-2x2x1")
    ap.add_argument("--steps", type=int, default=40)
    args = ap.parse_args()
    robot = get_robot(args.robot)
    scene = get_scene("flat")
    pos = place_in_scene(robot, scene)
    c0 = contact_vertices(pos, scene.terrain)
    com0 = centre_of_mass(pos, robot.masses)
    ctl = make_controller(robot, scene.terrain, (), PlanOptions().locomotion)
    limit = robot.limits.max_length
    print(f"{robot.name}: {robot.n_vertices} joints, {c0.size} contacts at the start, length limit {limit} m")
    head = ("contacts", "status", "steps", "short of edge (m)", "longest (m)", "lifted", "time (s)")
    print("{:<10} {:<11} {:>5} {:>18} {:>12} {:>6} {:>8}".format(*head))
    for lift in (False, True):
        t0 = time.perf_counter()
        e = drive(
            ctl, pos, com0[:2] + np.array([5.0, 0.0]), goal=None, goal_tolerance=0.3, max_steps=args.steps, lift=lift
        )
        wall = time.perf_counter() - t0
        steps = [f.positions for f in e.frames if not f.rolled]
        last = steps[-1] if steps else pos  # the last commanded frame, before any roll
        com = centre_of_mass(last, robot.masses)[:2]
        poly = support_polygon(pos, c0)  # the starting face; its leading edge is its largest x
        short = float(np.max(pos[poly.vertices, 0]) - com[0]) if e.status != "rolled" else 0.0
        lifted = int(np.sum(height_above_ground(last[c0], scene.terrain) > TOL.contact_atol))
        Lmax = float(lengths(last, robot.edges).max())
        row = ("lift" if lift else "all held", e.status, e.steps, short, Lmax, lifted, wall)
        print("{:<10} {:<11} {:>5} {:>18.3f} {:>12.3f} {:>6} {:>8.2f}".format(*row))


if __name__ == "__main__":
    main()
