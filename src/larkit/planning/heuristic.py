r"""The search's cost-to-go: a grid distance to the goal around the obstacles' footprints.

The straight-line distance pulls weighted A* into the face of a wall that lies across it:
every support state along the face looks closer to the goal than the way round its end,
and each costs certified steps to expand (measured on ``wall-detour``: 55 expansions in
60 s, all in front of the wall; docs/planning.md). :class:`GridHeuristic` instead gives
the length of the shortest 8-connected grid path from a point to the goal (Dijkstra from
the goal, :func:`scipy.sparse.csgraph.dijkstra`) in which a cell whose centre is within
``inflate`` of an obstacle's horizontal footprint costs ``blocked_cost`` times its length.
Blocked cells are dear, not forbidden, so every point has a finite cost-to-go: a goal
walled in (``closed-box``) still has one, and the search, not the heuristic, decides
what is reachable. The heuristic only orders the search; every edge is still certified.

On an open grid the path length is the octile distance, within 8.3 % above the
Euclidean and below it by at most one cell diagonal.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..constraints.obstacles import Box, Cylinder, Obstacle

__all__ = ["GridHeuristic", "footprint_distance"]


def footprint_distance(xy: np.ndarray, obstacle: Obstacle) -> np.ndarray:
    """Horizontal distance (m) from points ``xy`` ``(k, 2)`` to an obstacle's footprint (0 inside)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if isinstance(obstacle, Cylinder):
        return np.maximum(np.hypot(*(xy - np.asarray(obstacle.center)).T) - obstacle.radius, 0.0)
    assert isinstance(obstacle, Box)
    c, s = math.cos(obstacle.yaw), math.sin(obstacle.yaw)
    d = xy - np.asarray(obstacle.center[:2])
    local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)  # into the box's frame
    out = np.maximum(np.abs(local) - 0.5 * np.asarray(obstacle.size[:2]), 0.0)
    return np.hypot(out[:, 0], out[:, 1])


class GridHeuristic:
    """Cost-to-go ``h(xy)`` (m) to ``goal`` on a grid over ``region`` around ``obstacles``.

    Parameters
    ----------
    goal : (2,)
        m.
    region : (xmin, ymin, xmax, ymax)
        The grid's extent (m); points outside are clamped to it, plus their distance to it.
    obstacles : sequence of Box or Cylinder
    inflate : float
        Cells within this horizontal distance (m) of a footprint are blocked.
    resolution : float
        Cell size (m).
    blocked_cost : float
        Cost of a blocked cell per metre crossed, relative to a free one.
    """

    def __init__(
        self,
        goal: np.ndarray,
        region: Sequence[float],
        obstacles: Sequence[Obstacle],
        *,
        inflate: float,
        resolution: float,
        blocked_cost: float = 20.0,
    ) -> None:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        self.goal = np.asarray(goal, dtype=np.float64)
        xmin, ymin, xmax, ymax = (float(v) for v in region)
        xmin, xmax = min(xmin, self.goal[0]), max(xmax, self.goal[0])
        ymin, ymax = min(ymin, self.goal[1]), max(ymax, self.goal[1])
        self.res = float(resolution)
        self.nx = max(2, math.ceil((xmax - xmin) / self.res) + 1)
        self.ny = max(2, math.ceil((ymax - ymin) / self.res) + 1)
        self.origin = np.array([xmin, ymin])
        gx = xmin + self.res * np.arange(self.nx)
        gy = ymin + self.res * np.arange(self.ny)
        X, Y = np.meshgrid(gx, gy)  # (ny, nx)
        pts = np.stack([X.ravel(), Y.ravel()], axis=1)
        weight = np.ones(pts.shape[0])
        solid = np.zeros(pts.shape[0], dtype=bool)
        for o in obstacles:
            d = footprint_distance(pts, o)
            weight[d <= inflate] = blocked_cost
            solid |= d <= 0.5 * self.res  # the footprint itself, at least one cell across
        self.blocked = (weight > 1.0).reshape(self.ny, self.nx)
        self.solid = solid.reshape(self.ny, self.nx)
        idx = np.arange(pts.shape[0]).reshape(self.ny, self.nx)
        rows, cols, vals = [], [], []
        for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
            a = idx[max(0, -di) : self.ny - max(0, di), max(0, -dj) : self.nx - max(0, dj)]
            b = idx[max(0, di) : self.ny + min(0, di) or None, max(0, dj) : self.nx + min(0, dj) or None]
            step = self.res * math.hypot(di, dj)
            w = 0.5 * (weight[a.ravel()] + weight[b.ravel()]) * step  # half a cell on each side
            rows += [a.ravel(), b.ravel()]
            cols += [b.ravel(), a.ravel()]
            vals += [w, w]
        n = pts.shape[0]
        graph = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
        self._goal_cell = self._cell(self.goal)
        src = int(idx[self._goal_cell[1], self._goal_cell[0]])
        self.field = dijkstra(graph, indices=src).reshape(self.ny, self.nx)

    def _cell(self, xy: np.ndarray) -> tuple[int, int]:
        ij = np.rint((np.asarray(xy, dtype=np.float64) - self.origin) / self.res).astype(int)
        return int(np.clip(ij[0], 0, self.nx - 1)), int(np.clip(ij[1], 0, self.ny - 1))

    def __call__(self, xy: np.ndarray) -> float:
        """Cost-to-go (m) from ``xy`` ``(2,)``: the field at its nearest cell, plus the
        distance from the point to that cell's centre."""
        i, j = self._cell(xy)
        centre = self.origin + self.res * np.array([i, j])
        return float(self.field[j, i] + math.hypot(*(np.asarray(xy) - centre)))

    def _clear(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the segment from ``a`` to ``b`` crosses no blocked cell (sampled at a
        quarter cell); a start inside the inflated margin may leave it first, but never
        through a footprint."""
        n = max(2, math.ceil(4.0 * float(np.hypot(*(b - a))) / self.res) + 1)
        pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        ij = np.rint((pts - self.origin) / self.res).astype(int)
        i = np.clip(ij[:, 0], 0, self.nx - 1)
        j = np.clip(ij[:, 1], 0, self.ny - 1)
        if np.any(self.solid[j, i]):
            return False
        hit = self.blocked[j, i]
        free = np.flatnonzero(~hit)
        return bool(free.size) and not bool(np.any(hit[free[0] :]))

    def waypoint(self, xy: np.ndarray, ahead: float) -> np.ndarray:
        """Where to aim from ``xy``: the goal if the straight line to it is clear;
        otherwise the farthest point, within ``ahead`` m along the grid's shortest path
        (steepest descent of the field over the 8 neighbours), that ``xy`` sees in a
        straight line (the string pulled taut: the 8-connected path's zigzag would turn
        the aim by up to 22.5 degrees)."""
        xy = np.asarray(xy, dtype=np.float64)
        if self._clear(xy, self.goal):
            return self.goal.copy()
        i, j = self._cell(xy)
        travelled = 0.0
        path = []
        while travelled < ahead and (i, j) != self._goal_cell:
            best, nxt = self.field[j, i], None
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    a, b = i + di, j + dj
                    if (di or dj) and 0 <= a < self.nx and 0 <= b < self.ny and self.field[b, a] < best:
                        best, nxt = self.field[b, a], (a, b)
            if nxt is None:
                break
            travelled += self.res * math.hypot(nxt[0] - i, nxt[1] - j)
            i, j = nxt
            path.append(self.origin + self.res * np.array([float(i), float(j)]))
        if (i, j) == self._goal_cell:
            path[-1:] = [self.goal.copy()]
        for p in reversed(path):
            if self._clear(xy, p):
                return p
        return path[0] if path else self.goal.copy()
