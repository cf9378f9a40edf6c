"""The run folder of a plan: ``trajectory.npz``, ``plan.json``, ``plan.png``, ``summary.json``.

The trajectory records the scene (key ``scene``) and its terrain, so ``larkit check`` and
the viewer see the obstacles; the summary holds the issue's keys and the independent
checker's verdict: ``max_constraint_violation`` (m), the largest amount by which any
constraint measured in metres (lengths, ground, clearance, obstacles, ...) is violated in
any frame, 0 when all hold; ``constraint_violation_by_kind``, every check's largest
violation in its own unit (``{"name": {"violation": v, "unit": "m" | "rad" | "m/s"}}``),
so an angle or a rate is never compared with a distance; ``check_ok`` covers them all.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..runio import write_json_atomic
from ..trajectory import Trajectory, TrajectoryWriter
from .planner import PlanResult

__all__ = ["plot_plan", "write_plan"]


def _trajectory(result: PlanResult, path: Path) -> Trajectory:
    from ..locomotion.contacts import contact_vertices

    robot = result.robot
    with TrajectoryWriter(
        path,
        robot,
        task="plan",
        static={"terrain": result.scene.terrain, "scene": result.scene, "waypoints": result.goal[None, :]},
        flush_every_s=math.inf,
    ) as w:
        for k in range(result.positions.shape[0]):
            p = result.positions[k]
            on = np.zeros(robot.n_vertices, dtype=bool)
            on[contact_vertices(p, result.scene.terrain)] = True
            rates = None if k == 0 else result.length_rates[k - 1]
            w.append(float(result.time[k]), p, length_rates=rates, contacts=on, rolled=bool(result.rolled[k]))
    return w.close()


def plot_plan(result: PlanResult, out: str | Path) -> Path:
    """Top-down figure: obstacles, the footprints (support polygons), the CoM path, start and goal."""
    from matplotlib.patches import Circle, Polygon

    from ..constraints.obstacles import Box
    from ..outputs._style import new_figure, save_figure, style_context

    out = Path(out)
    scene = result.scene
    com = result.com
    with style_context():
        fig = new_figure((6.5, 5.0))
        ax = fig.add_subplot(1, 1, 1)
        for o in scene.obstacles:
            if isinstance(o, Box):
                c, s = math.cos(o.yaw), math.sin(o.yaw)
                hx, hy = 0.5 * o.size[0], 0.5 * o.size[1]
                corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ np.array([[c, s], [-s, c]])
                ax.add_patch(Polygon(corners + np.asarray(o.center[:2]), closed=True, color="#777777", alpha=0.8))
            else:
                ax.add_patch(Circle(o.center, o.radius, color="#777777", alpha=0.8))
        for k, sup in enumerate(result.supports):
            poly = np.asarray(sup["polygon"])
            if poly.shape[0] >= 3:
                ax.add_patch(Polygon(poly, closed=True, fill=False, lw=0.8, color="C0", alpha=0.4 + 0.6 * (k == 0)))
        ax.plot(com[:, 0], com[:, 1], color="C1", lw=1.5, label="centre of mass")
        ax.plot(com[0, 0], com[0, 1], "o", color="C2", label="start")
        ax.add_patch(
            Circle(
                (float(result.goal[0]), float(result.goal[1])), scene.goal_tolerance, fill=False, color="C3", ls="--"
            )
        )
        ax.plot(*result.goal, "*", color="C3", ms=10, label="goal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.autoscale_view()
        state = "reached" if result.reached else f"not reached ({result.reason})"
        ax.set_title(f"{result.robot.name} in {scene.name}: {state}, {result.rolls} rolls")
        ax.legend(loc="best", fontsize=7)
        return save_figure(fig, out)


def write_plan(result: PlanResult, out_dir: str | Path, *, figure: bool = True) -> dict[str, Any]:
    """Write the run folder and return the summary (also in ``summary.json``)."""
    from ..check import check_trajectory

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    traj = _trajectory(result, out / "trajectory.npz")
    write_json_atomic(
        out / "plan.json",
        {
            "robot": result.robot.name,
            "scene": result.scene.name,
            "goal": result.goal.tolist(),
            "supports": result.supports,
        },
    )
    report = check_trajectory(traj)
    violation = {c.name: max(0.0, -float(c.worst)) if math.isfinite(c.worst) else 0.0 for c in report.results}
    by_kind = {c.name: {"violation": violation[c.name], "unit": c.unit} for c in report.results}
    metres = [violation[c.name] for c in report.results if c.unit == "m"]
    summary = dict(result.summary())
    summary.update(
        {
            "robot": result.robot.name,
            "scene": result.scene.name,
            "goal": result.goal.tolist(),
            "max_constraint_violation": max(metres, default=0.0),
            "max_constraint_violation_unit": "m",
            "constraint_violation_by_kind": by_kind,
            "check_ok": bool(report.ok),
            "complete": True,
            "check": {c.name: (c.worst if math.isfinite(c.worst) else None) for c in report.results},
        }
    )
    if figure:
        plot_plan(result, out / "plan.png")
    write_json_atomic(out / "summary.json", summary)
    return summary
