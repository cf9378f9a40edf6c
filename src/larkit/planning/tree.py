r"""The roll-graph search as a random tree of support states (PRT-like), beside weighted A*.

The VTT group's PRT grows a tree of support triangles towards the goal: sample a point
(the goal with probability ``goal_bias``, else uniformly in the region), take the tree
node whose centre of mass is nearest to it, and roll that node once toward it. Here the
tree grows over the same roll graph and the same certified edges as :mod:`.search`: a
node's actions are the aim points of :func:`.search._targets` (beyond the middle of each
support edge, and the goal), and the action taken is the one whose aim direction is
closest to the sample's direction (the goal aim for a goal sample). An edge is accepted
only when every step and the roll are certified (:func:`.primitives.drive`), so every
node of the tree was reached feasibly.

Each (node, action) pair is tried at most once; a sample whose nearest node has no
untried action goes to the nearest node that has one. So the tree is complete over the
roll graph of the bounded region: when no node has an untried action the search ends
``exhausted``, as A* does. New nodes are merged on the same key as A* (support vertices
and centre-of-mass cell): a child landing in a cell the tree already holds is rejected
as a revisit.

``nodes_expanded`` counts the distinct tree nodes an edge was tried from (A*'s
expansions try every action of a node at once); the node budget ``max_nodes`` bounds it.

Determinism: every random choice draws from ``numpy.random.default_rng(seed)`` and ties
go to the lower index; the same inputs and seed give the same plan.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..kinematics import centre_of_mass, lengths
from ..locomotion.contacts import contact_vertices
from ..locomotion.controller import Controller
from .primitives import drive
from .search import Node, SearchOptions, SearchResult, _child, _targets

__all__ = ["tree_search"]


def _pick_action(com: np.ndarray, aims: list[np.ndarray], untried: list[int], sample: np.ndarray) -> int:
    """The untried action whose aim direction from ``com`` is closest to the sample's."""
    want = sample - com
    nw = float(np.hypot(*want))
    if nw < 1e-12:
        return untried[0]
    best, best_cos = untried[0], -math.inf
    for k in untried:
        d = aims[k] - com
        nd = float(np.hypot(*d))
        c = float(d @ want) / (nd * nw) if nd > 1e-12 else -1.0
        if c > best_cos + 1e-12:
            best, best_cos = k, c
    return best


def tree_search(
    ctl: Controller,
    start: np.ndarray,
    goal: np.ndarray,
    goal_tolerance: float,
    region: tuple[float, float, float, float],
    options: SearchOptions = SearchOptions(),  # noqa: B008 (frozen: safe default)
) -> SearchResult:
    """Grow a random tree of certified support states from ``start`` ``(n, 3)`` to ``goal`` ``(2,)``.

    ``region`` ``(xmin, ymin, xmax, ymax)`` bounds the centre of mass of every node and the
    samples (m). ``options.goal_bias`` is the probability of sampling the goal.
    """
    t0 = time.perf_counter()
    deadline = t0 + options.time_budget_s if math.isfinite(options.time_budget_s) else None
    robot = ctl.robot
    L = float(np.mean(lengths(robot.positions, robot.edges)))
    cell = options.cell if options.cell is not None else 0.3 * L
    reach = options.reach if options.reach is not None else 0.5 * L
    rng = np.random.default_rng(options.seed)
    goal = np.asarray(goal, dtype=np.float64)
    lo, hi = np.array(region[:2]), np.array(region[2:])

    def key(pos: np.ndarray, com: np.ndarray) -> tuple[Any, ...]:
        c = tuple(int(v) for v in contact_vertices(pos, ctl.terrain)) if options.merge_contacts else ()
        return (c, math.floor(com[0] / cell), math.floor(com[1] / cell))

    com0 = centre_of_mass(start, robot.masses)[:2]
    root = Node(0, start, tuple(int(v) for v in contact_vertices(start, ctl.terrain)), com0, 0.0, -1, [], 0, 0)
    nodes = [root]
    aims = [_targets(ctl, root, reach, goal)]
    untried = [list(range(len(aims[0])))]
    seen = {key(start, com0)}
    expanded_from: set[int] = set()
    tried = 0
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
            reached, reason, path_to(last), len(expanded_from), len(nodes), tried, rejected, time.perf_counter() - t0
        )

    if float(np.hypot(*(com0 - goal))) <= goal_tolerance:
        return result(True, "reached", 0)
    try:
        while True:
            if time.perf_counter() - t0 > options.time_budget_s:
                return result(False, "time_budget", closest)
            if options.max_edges is not None and tried >= options.max_edges:
                return result(False, "edge_budget", closest)
            open_ = [i for i in range(len(nodes)) if untried[i]]
            if not open_:
                return result(False, "exhausted", closest)
            to_goal = bool(rng.random() < options.goal_bias)
            sample = goal if to_goal else lo + rng.random(2) * (hi - lo)
            coms = np.array([nodes[i].com for i in open_])
            i = open_[int(np.argmin(np.hypot(*(coms - sample).T)))]
            if i not in expanded_from and len(expanded_from) >= options.max_nodes:
                # the budget is spent: only nodes already expanded may be tried further
                used = [j for j in open_ if j in expanded_from]
                if not used:
                    return result(False, "node_budget", closest)
                i = used[int(np.argmin(np.hypot(*(np.array([nodes[j].com for j in used]) - sample).T)))]
            node = nodes[i]
            k = 0 if to_goal and 0 in untried[i] else _pick_action(node.com, aims[i], untried[i], sample)
            untried[i].remove(k)
            expanded_from.add(i)
            tried += 1
            edge = drive(
                ctl,
                node.positions,
                aims[i][k],
                goal=goal,
                goal_tolerance=goal_tolerance,
                max_steps=options.max_steps_per_edge,
                deadline=deadline,
                lift=options.lift,
            )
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
            if kk in seen:
                rejected["revisit"] = rejected.get("revisit", 0) + 1
                continue
            seen.add(kk)
            nodes.append(child)
            aims.append(_targets(ctl, child, reach, goal))
            untried.append(list(range(len(aims[-1]))))
            if np.hypot(*(com - goal)) < np.hypot(*(nodes[closest].com - goal)):
                closest = child.index
    except KeyboardInterrupt:
        return result(False, "interrupted", closest)
