r"""The roll-graph search: weighted A* over support states, each edge carried out and certified.

A node is a configuration at rest on a support (the contact vertices and where the centre
of mass stands). Its successors come from driving the centre of mass, by certified
Algorithm 1 steps (:func:`.primitives.drive`), across each edge of its support polygon
until the robot rolls onto the next face, plus one drive straight at the goal. An edge
is accepted only when every step and the roll are certified, so every node the search
holds was reached feasibly and the returned plan is feasible frame by frame.

The search is weighted A*: ``f = g + w h``, ``g`` the centre of mass's horizontal path
length so far, ``h`` the straight-line distance to the goal, ``w >= 1`` (``w = 1``: the
cost is within the node spacing of optimal over the roll graph; larger ``w`` expands
fewer nodes). Nodes are merged on ``(support vertices, centre of mass cell)``, the cell
a fraction of the robot's mean actuator length, so the search over a bounded region is
finite: a goal that no certified edge can reach (inside a closed box) ends the search
with ``reached = False`` when the region is exhausted or the node or time budget is
spent, whichever comes first.

Determinism: ties in ``f`` are broken by insertion order, and the order in which a node's
edges are tried is shuffled by ``seed``; the same inputs and seed give the same plan.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..kinematics import centre_of_mass, lengths
from ..locomotion.contacts import contact_vertices, support_polygon
from ..locomotion.controller import Controller
from .primitives import EdgeResult, Frame, drive

__all__ = ["Node", "SearchOptions", "SearchResult", "search"]


@dataclass(frozen=True)
class SearchOptions:
    """Budgets and weights of the search.

    Attributes
    ----------
    weight : float
        ``w`` of ``f = g + w h`` (>= 1). 2.5 by measurement with the grid heuristic
        (``benchmarks/planning_weights.py``, docs/planning.md: fewer expansions on the
        wall scenes than 1.5, all reached by both).
    max_nodes : int
        Node expansions after which the search gives up.
    time_budget_s : float
        Wall-clock seconds after which the search gives up (``inf``: none).
    cell : float or None
        Centre-of-mass cell for merging nodes (m); ``None``: 0.3 x the mean actuator length.
    reach : float or None
        How far beyond a support edge the centre of mass is aimed (m); ``None``: 0.5 x
        the mean actuator length.
    max_steps_per_edge : int
        Motion steps an edge may take before it is abandoned.
    margin : float or None
        Extra room (m) around the region spanned by the start, goal and obstacles that the
        search may use; ``None``: 3 x the robot's size.
    seed : int
    merge_contacts : bool
        Merge nodes on (contact vertices, cell) (the default, measured in
        docs/planning.md) or, when False, on the cell alone (one node per cell: fewer
        nodes near an obstacle, at the price of completeness over supports).
    heuristic : str
        ``"grid"``: the grid distance around the obstacles' footprints
        (:class:`.heuristic.GridHeuristic`), with an extra edge per node aimed along its
        path; ``"euclidean"``: the straight line to the goal.
    inflate : float or None
        Footprints are inflated by this (m) in the grid heuristic; ``None``: 0.4 x the
        robot's size.
    lift : bool
        Trailing contacts may lift during an edge (:func:`.primitives.drive`).
    strategy : str
        ``"astar"`` (weighted A*, :func:`search`) or ``"tree"`` (a PRT-like random tree,
        :func:`.tree.tree_search`); chosen by measurement in docs/planning.md.
    goal_bias : float
        ``"tree"`` only: the probability of sampling the goal, in [0, 1].
    max_edges : int or None
        Edges tried (each a certified drive: the unit of work of both searches) after
        which the search gives up with ``"edge_budget"``; ``None``: no limit. Unlike the
        time budget it does not depend on the machine's load (``bench_planning.py``).
    """

    weight: float = 2.5
    max_nodes: int = 200
    time_budget_s: float = math.inf
    cell: float | None = None
    reach: float | None = None
    max_steps_per_edge: int = 40
    margin: float | None = None
    seed: int = 0
    merge_contacts: bool = True
    heuristic: str = "grid"
    inflate: float | None = None
    lift: bool = True
    strategy: str = "astar"
    goal_bias: float = 0.3
    max_edges: int | None = None


@dataclass
class Node:
    """A support state reached by a certified path from the start."""

    index: int
    positions: np.ndarray
    contacts: tuple[int, ...]
    com: np.ndarray
    g: float
    parent: int
    frames: list[Frame]
    rolls: int
    steps: int


def _child(
    index: int, parent: Node, parent_index: int, edge: EdgeResult, masses: np.ndarray, terrain: object | None
) -> Node:
    """The node an edge that rolled (or reached the goal) leads to from ``parent``."""
    pos = edge.positions
    assert pos is not None
    return Node(
        index,
        pos,
        tuple(int(v) for v in contact_vertices(pos, terrain)),
        centre_of_mass(pos, masses)[:2],
        parent.g + edge.path_length,
        parent_index,
        edge.frames,
        parent.rolls + sum(f.rolled for f in edge.frames),
        parent.steps + edge.steps,
    )


@dataclass
class SearchResult:
    """Outcome of :func:`search`.

    Attributes
    ----------
    reached : bool
    reason : str
        ``"reached"``, ``"exhausted"`` (no certified edge leads further: unreachable in
        the region), ``"node_budget"``, ``"edge_budget"``, ``"time_budget"`` or ``"interrupted"``.
    path : list of Node
        From the start to the goal node (or to the node of least cost-to-go).
    nodes_expanded : int
    nodes_created : int
    edges_tried : int
    edges_rejected : dict of str to int
        Why edges were rejected, counted.
    plan_time_s : float
    """

    reached: bool
    reason: str
    path: list[Node]
    nodes_expanded: int
    nodes_created: int
    edges_tried: int
    edges_rejected: dict[str, int] = field(default_factory=dict)
    plan_time_s: float = 0.0


def _targets(
    ctl: Controller, node: Node, reach: float, goal: np.ndarray, along: np.ndarray | None = None
) -> list[np.ndarray]:
    """Aim points: the goal (or ``along``, a point on the heuristic's path), and beyond the
    middle of each support edge."""
    pos = node.positions
    out = [goal.copy() if along is None else np.asarray(along, dtype=np.float64)]
    poly = support_polygon(pos, np.asarray(node.contacts, dtype=np.int64))
    if poly.k >= 2:
        pts = pos[poly.vertices, :2]
        centre = pts.mean(axis=0)
        for i, j in poly.edges():
            a, b = pts[i], pts[j]
            mid = 0.5 * (a + b)
            d = b - a
            normal = np.array([d[1], -d[0]]) / max(float(np.hypot(*d)), 1e-12)
            if normal @ (mid - centre) < 0:
                normal = -normal
            out.append(mid + reach * normal)
    return out


def search(
    ctl: Controller,
    start: np.ndarray,
    goal: np.ndarray,
    goal_tolerance: float,
    region: tuple[float, float, float, float],
    options: SearchOptions = SearchOptions(),
    heuristic: Callable[[np.ndarray], float] | None = None,
    along: Callable[[np.ndarray], np.ndarray] | None = None,
) -> SearchResult:
    """Weighted A* from the configuration ``start`` ``(n, 3)`` to ``goal`` ``(2,)``.

    ``region`` ``(xmin, ymin, xmax, ymax)`` bounds the centre of mass of every node (m).
    ``heuristic(com_xy)``: the cost-to-go (m); default the straight line to the goal.
    ``along(com_xy)``: a point to aim the first edge of a node at instead of the goal
    (:meth:`.heuristic.GridHeuristic.waypoint`). The time budget is checked before every
    motion step of an edge, so it holds within one step's time.
    """
    t0 = time.perf_counter()
    deadline = t0 + options.time_budget_s if math.isfinite(options.time_budget_s) else None
    robot = ctl.robot
    L = float(np.mean(lengths(robot.positions, robot.edges)))
    cell = options.cell if options.cell is not None else 0.3 * L
    reach = options.reach if options.reach is not None else 0.5 * L
    rng = np.random.default_rng(options.seed)
    goal = np.asarray(goal, dtype=np.float64)

    def h_of(com: np.ndarray) -> float:
        return float(np.hypot(*(com - goal))) if heuristic is None else float(heuristic(com))

    def key(pos: np.ndarray, com: np.ndarray) -> tuple[Any, ...]:
        c = tuple(int(v) for v in contact_vertices(pos, ctl.terrain)) if options.merge_contacts else ()
        return (c, math.floor(com[0] / cell), math.floor(com[1] / cell))

    com0 = centre_of_mass(start, robot.masses)[:2]
    root = Node(0, start, tuple(int(v) for v in contact_vertices(start, ctl.terrain)), com0, 0.0, -1, [], 0, 0)
    nodes = [root]
    best_g = {key(start, com0): 0.0}
    heap: list[tuple[float, int, int]] = [(options.weight * h_of(com0), 0, 0)]
    counter = 1
    expanded = tried = 0
    rejected: dict[str, int] = {}
    closest = 0

    def path_to(i: int) -> list[Node]:
        out = []
        while i >= 0:
            out.append(nodes[i])
            i = nodes[i].parent
        return out[::-1]

    def result(reached: bool, reason: str, last: int) -> SearchResult:
        return SearchResult(
            reached, reason, path_to(last), expanded, len(nodes), tried, rejected, time.perf_counter() - t0
        )

    if float(np.hypot(*(com0 - goal))) <= goal_tolerance:
        return result(True, "reached", 0)
    try:
        while heap:
            if expanded >= options.max_nodes:
                return result(False, "node_budget", closest)
            if time.perf_counter() - t0 > options.time_budget_s:
                return result(False, "time_budget", closest)
            _, _, i = heapq.heappop(heap)
            node = nodes[i]
            if node.g > best_g.get(key(node.positions, node.com), math.inf) + 1e-12:
                continue  # a cheaper way to this state was found after it was queued
            expanded += 1
            aim = None
            if along is not None:
                aim = along(node.com)
                if float(np.hypot(*(aim - goal))) <= 1e-9:
                    aim = None
            targets = _targets(ctl, node, reach, goal, aim)
            order = [0, *(1 + rng.permutation(len(targets) - 1))]
            for k in order:
                if options.max_edges is not None and tried >= options.max_edges:
                    return result(False, "edge_budget", closest)
                tried += 1
                edge: EdgeResult = drive(
                    ctl,
                    node.positions,
                    targets[k],
                    goal=goal,
                    goal_tolerance=goal_tolerance,
                    max_steps=options.max_steps_per_edge,
                    deadline=deadline,
                    lift=options.lift,
                )
                if edge.status == "time_budget":
                    return result(False, "time_budget", closest)
                if edge.status not in ("rolled", "goal"):
                    rejected[edge.status] = rejected.get(edge.status, 0) + 1
                    continue
                child = _child(len(nodes), node, i, edge, robot.masses, ctl.terrain)
                pos, com = child.positions, child.com
                if edge.status == "goal":
                    nodes.append(child)
                    return result(True, "reached", child.index)
                if not (region[0] <= com[0] <= region[2] and region[1] <= com[1] <= region[3]):
                    rejected["outside_region"] = rejected.get("outside_region", 0) + 1
                    continue
                kk = key(pos, com)
                if child.g >= best_g.get(kk, math.inf) - 1e-12:
                    rejected["revisit"] = rejected.get("revisit", 0) + 1
                    continue
                best_g[kk] = child.g
                nodes.append(child)
                h = h_of(com)
                if h < h_of(nodes[closest].com):  # the best partial plan: least cost-to-go
                    closest = child.index
                heapq.heappush(heap, (child.g + options.weight * h, counter, child.index))
                counter += 1
    except KeyboardInterrupt:
        return result(False, "interrupted", closest)
    return result(False, "exhausted", closest)
