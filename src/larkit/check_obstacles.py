"""The independent checker's obstacle check: every actuator keeps ``diameter / 2`` from
every obstacle of the trajectory's recorded scene, in every frame.

Its own route, sharing nothing with :mod:`larkit.constraints.obstacles` but the obstacle
data: the distance from a point to a box (in the box's frame, ``|max(|q| - e, 0)|``) or a
cylinder (radial and axial excess), sampled at ``_SAMPLES`` points along each actuator;
the distance along a segment is 1-Lipschitz in arc length, so a pair whose smallest
sample exceeds ``diameter / 2`` plus half the sample spacing is certified clear. The
others (near an obstacle) are refined by Brent's bounded method (scipy) around the best
sample; the distance is convex along the segment, so that is its minimum.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

__all__ = ["obstacle_check", "point_distance"]

_SAMPLES = 33


def point_distance(p: np.ndarray, obstacle: object) -> np.ndarray:
    """Distance (m) from points ``(..., 3)`` to a Box or Cylinder (0 inside)."""
    from .constraints.obstacles import Box

    if isinstance(obstacle, Box):
        c, s = math.cos(obstacle.yaw), math.sin(obstacle.yaw)
        d = p - np.asarray(obstacle.center)
        q = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], d[..., 2]], axis=-1)
        out = np.maximum(np.abs(q) - 0.5 * np.asarray(obstacle.size), 0.0)
        return np.sqrt(np.sum(out * out, axis=-1))
    cx, cy = obstacle.center  # type: ignore[attr-defined]
    r = np.sqrt((p[..., 0] - cx) ** 2 + (p[..., 1] - cy) ** 2)
    dr = np.maximum(r - obstacle.radius, 0.0)  # type: ignore[attr-defined]
    dz = np.maximum(np.maximum(obstacle.z_lo - p[..., 2], p[..., 2] - obstacle.z_hi), 0.0)  # type: ignore[attr-defined]
    return np.sqrt(dr * dr + dz * dz)


def obstacle_check(
    positions: np.ndarray, edges: np.ndarray, diameter: float, obstacles: tuple
) -> tuple[np.ndarray, np.ndarray]:
    """``g = d - diameter/2`` ``(T, m * o)`` (m) and members ``(m * o, 2)`` ``(actuator, obstacle)``.

    Values above the certified threshold are lower bounds (sample minimum minus half the
    spacing); the others are the refined minimum.
    """
    T = positions.shape[0]
    m, o = edges.shape[0], len(obstacles)
    g = np.full((T, m * o), np.inf)
    members = np.stack(np.meshgrid(np.arange(m), np.arange(o), indexing="ij"), axis=-1).reshape(-1, 2)
    if o == 0 or m == 0:
        return g[:, :0], members[:0]
    s = np.linspace(0.0, 1.0, _SAMPLES)
    a = positions[:, edges[:, 0]]  # (T, m, 3)
    b = positions[:, edges[:, 1]]
    pts = a[:, :, None, :] + s[None, None, :, None] * (b - a)[:, :, None, :]  # (T, m, S, 3)
    half_gap = 0.5 * np.linalg.norm(b - a, axis=2) / (_SAMPLES - 1)  # (T, m)
    r = 0.5 * diameter
    for j, ob in enumerate(obstacles):
        d = point_distance(pts, ob)  # (T, m, S)
        best = d.min(axis=2)
        lower = best - half_gap
        col = np.arange(m) * o + j
        g[:, col] = lower - r
        near_t, near_e = np.nonzero(lower - r < half_gap + 1e-3)
        for t, e in zip(near_t.tolist(), near_e.tolist(), strict=True):
            k = int(np.argmin(d[t, e]))
            lo, hi = s[max(k - 1, 0)], s[min(k + 1, _SAMPLES - 1)]
            pa, pb = a[t, e], b[t, e]
            res = minimize_scalar(
                lambda u, pa=pa, pb=pb, ob=ob: float(point_distance((pa + u * (pb - pa))[None], ob)[0]),
                bounds=(float(lo), float(hi)),
                method="bounded",
                options={"xatol": 1e-12},
            )
            g[t, e * o + j] = min(float(res.fun), float(d[t, e, k])) - r
    return g, members
