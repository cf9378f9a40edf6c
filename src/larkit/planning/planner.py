"""``plan``: place the robot in a scene, search the roll graph, return the certified plan.

Pure and in memory: :func:`plan` does no I/O; :mod:`.output` writes a run folder.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..constraints import ConstraintOptions, evaluate_constraints
from ..errors import InfeasibleStartError, InputError
from ..guards import resolve_force_limits
from ..kinematics import centre_of_mass, lengths
from ..locomotion.contacts import support_polygon
from ..locomotion.controller import LocomotionOptions, place_robot
from ..locomotion.rolling import RollError
from ..model import Robot
from ..scene import Scene
from ..tolerances import TOL
from .heuristic import GridHeuristic
from .primitives import make_controller
from .search import SearchOptions, SearchResult, search
from .tree import tree_search

__all__ = ["STRATEGIES", "PlanOptions", "PlanResult", "place_in_scene", "plan"]

#: The searches over the roll graph (``SearchOptions.strategy``).
STRATEGIES = ("astar", "tree")


#: The motion steps of an edge: 4 cm per step, no recovery ladder, the sound guard at its
#: default floor (issue 21: every step and every landing keeps sigma(H), sigma(R) >= it).
_EDGE_STEPS = LocomotionOptions(
    cost="formation", dt=0.1, speed=0.4, waypoint_tol=0.02, recovery=False, min_sigma=TOL.sound_sigma
)


@dataclass(frozen=True)
class PlanOptions:
    """Options of :func:`plan`.

    Attributes
    ----------
    search : SearchOptions
        Weight, node and time budgets, seed.
    locomotion : LocomotionOptions
        Step size, speed and cost of the motion steps along each edge. Recovery is off:
        an edge whose next step is infeasible (an obstacle in the way) is abandoned at
        once, and the search tries another edge, rather than the recovery ladder
        spending several solves a step going nowhere. Its ``min_sigma`` is the sound
        guard (default ``TOL.sound_sigma``; None: off): an edge whose step or landing
        would go below it is rejected like an infeasible one.
    force_limits : bool or None
        The statics' force limits in every step (issue 21's sound defaults): None, on
        exactly when the robot has force parameters; True or False to choose. When on, the
        locomotion options' ``force_limits`` is set for the edges.
    """

    search: SearchOptions = SearchOptions()  # noqa: RUF009 (frozen: safe default)
    locomotion: LocomotionOptions = _EDGE_STEPS
    force_limits: bool | None = None


@dataclass
class PlanResult:
    """A plan and the frames that carry it out.

    Attributes
    ----------
    robot : Robot
    scene : Scene
    goal : ndarray (2,)
    reached : bool
    reason : str
        See :class:`.search.SearchResult`.
    positions : ndarray (T, n, 3)
    time : ndarray (T,)
    length_rates : ndarray (T, m)
        Row ``k`` is the command from frame ``k`` to ``k + 1`` (last row zero).
    rolled : ndarray (T,) bool
    supports : list of dict
        The plan: each node's support polygon (``vertices``, ``polygon`` xy corners) and
        centre of mass.
    search : SearchResult
    """

    robot: Robot
    scene: Scene
    goal: np.ndarray
    reached: bool
    reason: str
    positions: np.ndarray
    time: np.ndarray
    length_rates: np.ndarray
    rolled: np.ndarray
    supports: list[dict[str, Any]]
    search: SearchResult
    guards: dict[str, Any] = field(default_factory=dict)

    @property
    def com(self) -> np.ndarray:
        return np.array([centre_of_mass(p, self.robot.masses) for p in self.positions])

    @property
    def distance_to_goal(self) -> float:
        return float(np.hypot(*(self.com[-1, :2] - self.goal)))

    @property
    def rolls(self) -> int:
        return int(np.count_nonzero(self.rolled))

    @property
    def steps(self) -> int:
        return int(self.positions.shape[0] - 1 - self.rolls)

    @property
    def path_length(self) -> float:
        c = self.com[:, :2]
        return float(np.sum(np.linalg.norm(np.diff(c, axis=0), axis=1)))

    def summary(self) -> dict[str, Any]:
        """The issue's keys (``max_constraint_violation`` is added by the checker)."""
        s = self.search
        return {
            "reached": bool(self.reached),
            "reason": self.reason,
            "distance_to_goal_m": self.distance_to_goal,
            "rolls": self.rolls,
            "steps": self.steps,
            "nodes_expanded": s.nodes_expanded,
            "nodes_created": s.nodes_created,
            "edges_tried": s.edges_tried,
            "edges_rejected": dict(s.edges_rejected),
            "plan_time_s": s.plan_time_s,
            "path_length_m": self.path_length,
            "straight_line_m": float(np.hypot(*(self.com[0, :2] - self.goal))),
            "guards": dict(self.guards),
        }


def place_in_scene(robot: Robot, scene: Scene) -> np.ndarray:
    """The start configuration ``(n, 3)``: the nominal shape turned by ``start_yaw``, its
    centre of mass over ``scene.start``, settled on the terrain; checked feasible.

    Raises
    ------
    InfeasibleStartError
        The settled start violates a constraint (inside an obstacle, say), named.
    """
    p = robot.positions - centre_of_mass(robot.positions, robot.masses)
    c, s = math.cos(scene.start_yaw), math.sin(scene.start_yaw)
    p = p @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    p[:, :2] += scene.start
    try:
        start = place_robot(dataclasses.replace(robot, positions=p), scene.terrain)
    except RollError as exc:
        raise InfeasibleStartError(f"start {scene.start.tolist()}: the robot cannot come to rest ({exc})") from None
    opts = ConstraintOptions(ground=True, terrain=scene.terrain, obstacles=scene.obstacles)
    cs = evaluate_constraints(robot, start, opts, within=0.0)
    bad = cs.violated(TOL.feasibility_atol)
    if bad.size:
        i = int(bad[np.argmin(cs.values[bad])])
        raise InfeasibleStartError(
            f"start {scene.start.tolist()}: infeasible, {cs.describe(i)} at {cs.values[i]:.3g}; move the start"
        )
    return start


def _region(scene: Scene, start: np.ndarray, goal: np.ndarray, margin: float | None) -> tuple[float, ...]:
    pts = [start[:, :2], goal[None, :]]
    for o in scene.obstacles:
        lo, hi = o.aabb()
        pts.append(np.array([lo[:2], hi[:2]]))
    allp = np.concatenate(pts)
    size = float(np.ptp(start[:, :2], axis=0).max())
    pad = 3.0 * size if margin is None else float(margin)
    lo, hi = allp.min(axis=0) - pad, allp.max(axis=0) + pad
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def plan(
    robot: Robot,
    scene: Scene,
    *,
    goal: tuple[float, float] | np.ndarray | None = None,
    options: PlanOptions = PlanOptions(),
) -> PlanResult:
    """Plan a certified motion of ``robot`` to the goal of ``scene`` (or ``goal``).

    Parameters
    ----------
    robot : Robot
    scene : Scene
    goal : (2,), optional
        Overrides ``scene.goal`` (m).
    options : PlanOptions

    Returns
    -------
    PlanResult
        ``reached`` False when the goal is unreachable within the region or the budget.

    Raises
    ------
    InputError
        No goal, or a bad option.
    InfeasibleStartError
        The start is infeasible.
    """
    g = scene.goal if goal is None else np.asarray(goal, dtype=np.float64)
    if g is None:
        raise InputError("plan: the scene has no goal; pass --goal X,Y")
    g = np.asarray(g, dtype=np.float64).reshape(-1)
    if g.shape != (2,) or not np.all(np.isfinite(g)):
        raise InputError(f"goal: expected two finite numbers, got {g.tolist()}")
    so = options.search
    if not (math.isfinite(so.weight) and so.weight >= 1):
        raise InputError(f"weight: must be a number >= 1, got {so.weight}")
    if not (isinstance(so.max_nodes, int) and so.max_nodes >= 1):
        raise InputError(f"max_nodes: must be a positive integer, got {so.max_nodes!r}")
    if not so.time_budget_s > 0:
        raise InputError(f"time_budget_s: must be > 0 s, got {so.time_budget_s}")
    if so.strategy not in STRATEGIES:
        raise InputError(f"strategy: expected one of {', '.join(STRATEGIES)}, got {so.strategy!r}")
    if so.max_edges is not None and not (isinstance(so.max_edges, int) and so.max_edges >= 1):
        raise InputError(f"max_edges: must be a positive integer or None, got {so.max_edges!r}")
    if not (0.0 <= so.goal_bias <= 1.0):
        raise InputError(f"goal_bias: must be within [0, 1], got {so.goal_bias}")
    if so.heuristic not in ("grid", "euclidean"):
        raise InputError(f"heuristic: expected 'grid' or 'euclidean', got {so.heuristic!r}")
    if so.inflate is not None and not (math.isfinite(so.inflate) and so.inflate >= 0):
        raise InputError(f"inflate: must be a number >= 0 m, got {so.inflate}")
    forces = resolve_force_limits(options.force_limits, robot) or options.locomotion.force_limits
    loco = dataclasses.replace(options.locomotion, force_limits=forces)
    start = place_in_scene(robot, scene)
    ctl = make_controller(robot, scene.terrain, scene.obstacles, loco)
    region = _region(scene, start, g, so.margin)
    h = along = None
    if so.heuristic == "grid":
        size = float(np.ptp(start[:, :2], axis=0).max())
        L = float(np.mean(lengths(robot.positions, robot.edges)))
        grid = GridHeuristic(
            g,
            region,
            scene.obstacles,
            inflate=0.4 * size if so.inflate is None else so.inflate,
            resolution=max(0.05, 0.1 * L),
        )
        h = grid

        def along(xy: np.ndarray) -> np.ndarray:
            return grid.waypoint(xy, 3.0 * L)

    if so.strategy == "tree":  # the tree samples its own aims: no heuristic
        res = tree_search(ctl, start, g, scene.goal_tolerance, region, so)  # type: ignore[arg-type]
    else:
        res = search(ctl, start, g, scene.goal_tolerance, region, so, heuristic=h, along=along)  # type: ignore[arg-type]
    frames_pos = [start]
    times = [0.0]
    rates: list[np.ndarray] = []
    rolled = [False]
    supports = []
    for node in res.path:
        for f in node.frames:
            rates.append(f.L_dot)
            frames_pos.append(f.positions)
            times.append(times[-1] + f.dt)
            rolled.append(f.rolled)
        c = np.asarray(node.contacts, dtype=np.int64)
        poly = support_polygon(node.positions, c)
        supports.append(
            {
                "vertices": [int(v) for v in poly.vertices],
                "polygon": node.positions[poly.vertices, :2].tolist(),
                "com": node.com.tolist(),
                "rolls": node.rolls,
                "steps": node.steps,
            }
        )
    rates.append(np.zeros(robot.n_edges))
    pos = np.array(frames_pos)
    return PlanResult(
        robot,
        scene,
        g,
        res.reached,
        res.reason,
        pos,
        np.array(times),
        np.array(rates),
        np.array(rolled),
        supports,
        res,
        {"sigma": loco.min_sigma, "force_limits": bool(forces)},
    )
