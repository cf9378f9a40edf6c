"""Obstacles: every actuator's axis keeps at least ``diameter / 2`` from every obstacle.

``g = d(segment, obstacle) - diameter / 2 >= 0`` (metres) for each actuator and each
obstacle whose bounding box is near it (the broad phase below). Every joint is an end of
an actuator, so a joint outside the obstacle by at least ``diameter / 2`` follows.

Obstacles are closed convex solids:

* :class:`Box` a box with centre, size and a yaw about the vertical;
* :class:`Cylinder` a vertical cylinder with a radius between two heights.

Distances are exact (up to round-off). The distance from a point of the segment
``P(t) = a + t (b - a)`` to a convex solid is a convex function of ``t``:

* box, in its own frame: the solid is ``|x_k| <= e_k``; the squared distance is a sum
  over coordinates of ``(P_k(t) - clamp(P_k(t)))^2``, a convex quadratic on each piece
  between the parameters where ``P(t)`` crosses a face plane (at most six), so the
  minimum is found in closed form on each of the at most seven pieces;
* cylinder: on each piece between the crossings of the two end planes and of the
  infinite cylinder surface (found in closed form) the distance is either ``|z - z_end|``
  (linear), ``r(t) - radius`` (minimum in closed form) or the distance to a rim circle,
  which is convex; the latter is minimised by golden-section search to round-off.

Gradient (envelope theorem, as in :mod:`.segments`): with ``n`` the unit vector from the
obstacle's closest point to the segment's, ``dd/da = (1 - t*) n``, ``dd/db = t* n``.
Where the closest point is not unique (a segment parallel to a face, or to the axis
beside the cylinder) the middle of the stretch is taken, as in :mod:`.segments`.
Where ``d = 0`` (the segment touches or enters the solid) ``n`` is zero: such a start is
infeasible and the step never goes there, since it keeps every ``g >= margin``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ._block import Block, vertex_cols

__all__ = [
    "Box",
    "Cylinder",
    "Obstacle",
    "ObstacleDistance",
    "candidate_obstacle_pairs",
    "obstacle_block",
    "pair_values",
    "segment_obstacle_distance",
    "segment_values",
]

#: Golden-section iterations on a rim piece: 0.618^90 ~ 1e-19 of the piece, below round-off.
_GOLDEN_ITERATIONS = 90


@dataclass(frozen=True)
class Box:
    """A box: centre ``(3,)`` (m), full ``size`` ``(3,)`` (m), ``yaw`` (rad) about +z."""

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0

    def __post_init__(self) -> None:
        vals = (*self.center, *self.size, self.yaw)
        if len(self.center) != 3 or len(self.size) != 3 or not all(math.isfinite(v) for v in vals):
            raise InputError(f"box: center and size need 3 finite numbers each, got {self.center}, {self.size}")
        if not all(s > 0 for s in self.size):
            raise InputError(f"box: every size must be > 0 m, got {self.size}")

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds ``(lo (3,), hi (3,))`` (m)."""
        c, s = abs(math.cos(self.yaw)), abs(math.sin(self.yaw))
        hx, hy, hz = (0.5 * v for v in self.size)
        half = np.array([c * hx + s * hy, s * hx + c * hy, hz])
        return np.asarray(self.center) - half, np.asarray(self.center) + half

    def to_spec(self) -> dict:
        return {"type": "box", "center": list(self.center), "size": list(self.size), "yaw_deg": math.degrees(self.yaw)}


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder: axis through ``center`` ``(2,)`` (m), ``radius`` (m), ``z_lo <= z <= z_hi`` (m)."""

    center: tuple[float, float]
    radius: float
    z_lo: float
    z_hi: float

    def __post_init__(self) -> None:
        vals = (*self.center, self.radius, self.z_lo, self.z_hi)
        if len(self.center) != 2 or not all(math.isfinite(v) for v in vals):
            raise InputError(f"cylinder: center needs 2 finite numbers, radius and heights finite, got {vals}")
        if not self.radius > 0 or not self.z_hi > self.z_lo:
            raise InputError(f"cylinder: needs radius > 0 and z_hi > z_lo, got {self.radius}, {self.z_lo}..{self.z_hi}")

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        cx, cy = self.center
        r = self.radius
        return np.array([cx - r, cy - r, self.z_lo]), np.array([cx + r, cy + r, self.z_hi])

    def to_spec(self) -> dict:
        return {
            "type": "cylinder",
            "center": list(self.center),
            "radius": self.radius,
            "z_lo": self.z_lo,
            "z_hi": self.z_hi,
        }


Obstacle = Box | Cylinder


@dataclass(frozen=True)
class ObstacleDistance:
    """Distances from segments to obstacles with the closest points' data.

    Attributes
    ----------
    distance : ndarray (k,), metres
    t : ndarray (k,)
        Parameter of the segment's closest point.
    normal : ndarray (k, 3)
        Unit vector from the obstacle's closest point to the segment's (zero where ``d = 0``).
    """

    distance: np.ndarray
    t: np.ndarray
    normal: np.ndarray

    def gradient(self) -> np.ndarray:
        """``dd/d(a, b)``, shape ``(k, 6)``."""
        t = self.t[:, None]
        return np.concatenate([(1 - t) * self.normal, t * self.normal], axis=1)


def _pieces(breaks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Intervals ``(lo, hi)`` ``(k, p)`` between sorted breakpoints in [0, 1] (empty ones have lo == hi)."""
    b = np.sort(np.clip(np.where(np.isfinite(breaks), breaks, 0.0), 0.0, 1.0), axis=1)
    b = np.concatenate([np.zeros((b.shape[0], 1)), b, np.ones((b.shape[0], 1))], axis=1)
    return b[:, :-1], b[:, 1:]


def _flat_middle(lo: np.ndarray, hi: np.ndarray, f_lo: np.ndarray, f_hi: np.ndarray, d: np.ndarray, t: np.ndarray):
    """Where the minimum is attained on a whole interval (a segment parallel to a face), the
    middle of that interval, as :mod:`.segments` does: its gradient is the average of the
    one-sided ones. A convex function equal to its minimum at both ends of a piece is
    constant on it, so the interval is the union of such pieces."""
    tol = 1e-12 * (1.0 + d)[:, None]
    flat = (f_lo <= d[:, None] + tol) & (f_hi <= d[:, None] + tol) & (hi > lo)
    any_flat = np.any(flat, axis=1)
    if not np.any(any_flat):
        return t
    t1 = np.min(np.where(flat, lo, 2.0), axis=1)
    t2 = np.max(np.where(flat, hi, -1.0), axis=1)
    return np.where(any_flat, 0.5 * (t1 + t2), t)


def _box_distance(a: np.ndarray, b: np.ndarray, box: Box) -> ObstacleDistance:
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    Rw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # local -> world
    ctr = np.asarray(box.center)
    e = 0.5 * np.asarray(box.size)
    pa = (a - ctr) @ Rw  # world -> local (rows times R = R^T applied)
    w = (b - a) @ Rw
    with np.errstate(divide="ignore", invalid="ignore"):
        breaks = np.concatenate([(-e - pa) / w, (e - pa) / w], axis=1)  # (k, 6); inf/nan when parallel
    lo, hi = _pieces(breaks)
    mid = 0.5 * (lo + hi)
    # on each piece, coordinate k is clamped to target_k (-e, +e) or free (inside its slab)
    pm = pa[:, None, :] + mid[:, :, None] * w[:, None, :]  # (k, p, 3)
    target = np.clip(pm, -e, e)
    outside = (pm < -e) | (pm > e)
    # f(t) = sum_out (pa + t w - target)^2 -> minimiser t = -sum (pa - target) w / sum w^2
    r0 = np.where(outside, pa[:, None, :] - target, 0.0)
    ww = np.where(outside, w[:, None, :], 0.0)
    A = np.einsum("kpi,kpi->kp", ww, ww)
    B = np.einsum("kpi,kpi->kp", r0, ww)
    with np.errstate(divide="ignore", invalid="ignore"):
        tstar = np.where(A > 0, -B / A, mid)
    tstar = np.clip(tstar, lo, hi)
    p = pa[:, None, :] + tstar[:, :, None] * w[:, None, :]
    diff = p - np.clip(p, -e, e)
    d2 = np.einsum("kpi,kpi->kp", diff, diff)
    best = np.argmin(d2, axis=1)
    rows = np.arange(a.shape[0])
    t = tstar[rows, best]

    def dist(tt: np.ndarray) -> np.ndarray:
        q = pa[:, None, :] + tt[:, :, None] * w[:, None, :]
        return np.linalg.norm(q - np.clip(q, -e, e), axis=2)

    t = _flat_middle(lo, hi, dist(lo), dist(hi), np.sqrt(d2[rows, best]), t)
    p1 = pa + t[:, None] * w
    dvec = p1 - np.clip(p1, -e, e)
    d = np.linalg.norm(dvec, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        n_local = np.where(d[:, None] > 0, dvec / d[:, None], 0.0)
    return ObstacleDistance(d, t, n_local @ Rw.T)


def _point_cylinder(p: np.ndarray, cyl: Cylinder) -> tuple[np.ndarray, np.ndarray]:
    """Distance ``(...)`` and the vector from the closest point of ``cyl`` to ``p`` ``(..., 3)``."""
    cx, cy = cyl.center
    dx, dy = p[..., 0] - cx, p[..., 1] - cy
    r = np.hypot(dx, dy)
    scale = np.where(r > cyl.radius, (r - cyl.radius) / np.where(r > 0, r, 1.0), 0.0)
    vz = p[..., 2] - np.clip(p[..., 2], cyl.z_lo, cyl.z_hi)
    vec = np.stack([dx * scale, dy * scale, vz], axis=-1)
    return np.sqrt(np.einsum("...i,...i->...", vec, vec)), vec


def _cylinder_distance(a: np.ndarray, b: np.ndarray, cyl: Cylinder) -> ObstacleDistance:
    k = a.shape[0]
    w = b - a
    ux, uy = a[:, 0] - cyl.center[0], a[:, 1] - cyl.center[1]
    wx, wy = w[:, 0], w[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        tz = np.stack([(cyl.z_lo - a[:, 2]) / w[:, 2], (cyl.z_hi - a[:, 2]) / w[:, 2]], axis=1)
        # |u + t w|^2 = R^2: A t^2 + 2 B t + C = 0
        A = wx * wx + wy * wy
        B = ux * wx + uy * wy
        C = ux * ux + uy * uy - cyl.radius**2
        disc = B * B - A * C
        sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
        tr = np.stack([(-B - sq) / A, (-B + sq) / A], axis=1)
        t_axis = np.where(A > 0, -B / A, np.nan)  # closest approach of the horizontal line to the axis
    lo, hi = _pieces(np.concatenate([tz, tr, t_axis[:, None]], axis=1))  # (k, 6)
    mid = 0.5 * (lo + hi)
    pm = a[:, None, :] + mid[:, :, None] * w[:, None, :]
    rm = np.hypot(pm[..., 0] - cyl.center[0], pm[..., 1] - cyl.center[1])
    radial_out = rm > cyl.radius
    axial_out = (pm[..., 2] < cyl.z_lo) | (pm[..., 2] > cyl.z_hi)

    def dist(t: np.ndarray) -> np.ndarray:
        return _point_cylinder(a[:, None, :] + t[..., None] * w[:, None, :], cyl)[0]

    # Each piece's distance is convex (the distance to a convex set along a line) and, on
    # a piece, smooth; the closed-form candidates below cover pieces where it is linear or
    # r(t) - R; golden section covers the rim pieces (both outside). Every candidate is a
    # feasible t, so the minimum over them is never below the true one.
    cands = [lo, hi]
    if np.any(radial_out & ~axial_out):
        cands.append(np.clip(np.where(np.isfinite(t_axis), t_axis, 0.0)[:, None], lo, hi))
    both = radial_out & axial_out
    if np.any(both):
        gl, gh = lo.copy(), hi.copy()
        inv = 0.5 * (math.sqrt(5.0) - 1.0)
        x1 = gh - inv * (gh - gl)
        x2 = gl + inv * (gh - gl)
        f1, f2 = dist(x1), dist(x2)
        for _ in range(_GOLDEN_ITERATIONS):
            left = f1 <= f2  # the minimum of a convex function lies in [gl, x2], else in [x1, gh]
            gh = np.where(left, x2, gh)
            gl = np.where(left, gl, x1)
            keep_x, keep_f = np.where(left, x1, x2), np.where(left, f1, f2)
            xn = np.where(left, gh - inv * (gh - gl), gl + inv * (gh - gl))
            fn = dist(xn)
            x1, f1 = np.where(left, xn, keep_x), np.where(left, fn, keep_f)
            x2, f2 = np.where(left, keep_x, xn), np.where(left, keep_f, fn)
        cands.append(np.where(both, 0.5 * (gl + gh), lo))
    T = np.concatenate(cands, axis=1)
    D = dist(T)
    best = np.argmin(D, axis=1)
    rows = np.arange(k)
    t = _flat_middle(lo, hi, dist(lo), dist(hi), D[rows, best], T[rows, best])
    d, vec = _point_cylinder(a + t[:, None] * w, cyl)
    with np.errstate(divide="ignore", invalid="ignore"):
        n = np.where(d[:, None] > 0, vec / d[:, None], 0.0)
    return ObstacleDistance(d, t, n)


def segment_obstacle_distance(a: np.ndarray, b: np.ndarray, obstacle: Obstacle) -> ObstacleDistance:
    """Exact distance from segments ``a -> b`` ``(k, 3)`` to one obstacle (metres)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    if a.shape[0] == 0:
        return ObstacleDistance(np.zeros(0), np.zeros(0), np.zeros((0, 3)))
    if isinstance(obstacle, Box):
        return _box_distance(a, b, obstacle)
    if isinstance(obstacle, Cylinder):
        return _cylinder_distance(a, b, obstacle)
    raise InputError(f"obstacle: expected a Box or a Cylinder, got {type(obstacle).__name__}")


def candidate_obstacle_pairs(
    positions: np.ndarray, edges: np.ndarray, obstacles: tuple[Obstacle, ...], thr: float
) -> np.ndarray:
    """Pairs ``(k, 2)`` ``(edge, obstacle)`` whose distance may be below ``thr`` (m).

    The distance between a segment and an obstacle is at least the gap between their
    axis-aligned bounding boxes, so pairs whose gap is ``>= thr`` are dropped (a proven
    lower bound; a round-off slack keeps every pair that could be closer).
    """
    if not obstacles or edges.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    pa, pb = positions[edges[:, 0]], positions[edges[:, 1]]
    slo, shi = np.minimum(pa, pb), np.maximum(pa, pb)
    lo = np.array([o.aabb()[0] for o in obstacles])  # (o, 3)
    hi = np.array([o.aabb()[1] for o in obstacles])
    gap = np.maximum(0.0, np.maximum(lo[None] - shi[:, None], slo[:, None] - hi[None]))  # (m, o, 3)
    g = np.sqrt(np.einsum("moi,moi->mo", gap, gap))
    slack = 1e-9 * (1.0 + float(np.max(np.abs(positions), initial=0.0)))
    e, o = np.nonzero(g < thr + slack) if np.isfinite(thr) else np.nonzero(np.ones_like(g, dtype=bool))
    return np.stack([e, o], axis=1).astype(np.int64)


def segment_values(
    a: np.ndarray, b: np.ndarray, ids: np.ndarray, obstacles: tuple[Obstacle, ...], diameter: float
) -> tuple[np.ndarray, np.ndarray]:
    """Values ``d - diameter/2`` ``(k,)`` (m) and gradients ``(k, 6)`` of segments ``a -> b``
    ``(k, 3)`` against obstacles ``obstacles[ids[i]]``."""
    values = np.zeros(ids.shape[0])
    grads = np.zeros((ids.shape[0], 6))
    for j in np.unique(ids):
        rows = np.flatnonzero(ids == j)
        od = segment_obstacle_distance(a[rows], b[rows], obstacles[int(j)])
        values[rows] = od.distance - 0.5 * diameter
        grads[rows] = od.gradient()
    return values, grads


def pair_values(
    positions: np.ndarray, edges: np.ndarray, obstacles: tuple[Obstacle, ...], pairs: np.ndarray, diameter: float
) -> tuple[np.ndarray, np.ndarray]:
    """Values ``(k,)`` ``d - diameter/2`` and gradients ``(k, 6)`` for ``(edge, obstacle)`` pairs ``(k, 2)``."""
    e = edges[pairs[:, 0]]
    return segment_values(positions[e[:, 0]], positions[e[:, 1]], pairs[:, 1], obstacles, diameter)


def obstacle_block(
    positions: np.ndarray,
    edges: np.ndarray,
    obstacles: tuple[Obstacle, ...],
    diameter: float,
    within: float = np.inf,
) -> Block:
    """Obstacle constraints with ``g < within``: ``g = d(actuator axis, obstacle) - diameter/2`` (m).

    Returns
    -------
    Block
        members ``(edge, obstacle, -1)``; the gradient w.r.t. the actuator's two joints.
    """
    pairs = candidate_obstacle_pairs(positions, edges, obstacles, 0.5 * diameter + within)
    values, grads = pair_values(positions, edges, obstacles, pairs, diameter)
    if np.isfinite(within):
        keep = np.flatnonzero(values < within)
        pairs, values, grads = pairs[keep], values[keep], grads[keep]
    members = np.full((pairs.shape[0], 3), -1, dtype=np.int64)
    members[:, :2] = pairs
    cols = vertex_cols(edges[pairs[:, 0]]) if pairs.size else np.zeros((0, 6), dtype=np.int64)
    return Block(values, members, cols, grads)
