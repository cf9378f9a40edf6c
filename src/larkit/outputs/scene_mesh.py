"""The obstacles of a planning scene as polygon meshes, for the figures, animations and viewer.

A box (:class:`larkit.constraints.obstacles.Box`) is its 8 corners, turned by its yaw, and
6 quadrilateral faces; a vertical cylinder (:class:`~larkit.constraints.obstacles.Cylinder`)
is a prism on a regular polygon of ``sides`` vertices inscribed in its circle, one vertex
at each of the angles 0, 90, 180 and 270 degrees (``sides`` a multiple of 4), so its
bounding box is the cylinder's. A cylinder is drawn from the lowest terrain point under
its rim (where it stands; the solid reaches on below the ground, ``docs/scene-format.md``)
to its top.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..constraints.obstacles import Box, Cylinder

__all__ = ["CYLINDER_SIDES", "clip_polygon", "obstacle_meshes"]

#: Sides of the polygon a cylinder is drawn on (a multiple of 4, see the module docstring).
CYLINDER_SIDES = 32


def _box(o: Box) -> tuple[np.ndarray, list[list[int]]]:
    hx, hy, hz = (0.5 * v for v in o.size)
    corners = np.array([[sx * hx, sy * hy, sz * hz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)])
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    verts = corners @ rot.T + np.asarray(o.center, dtype=np.float64)
    # corner index = 4 iz + 2 iy + ix
    faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    return verts, faces


def _cylinder(o: Cylinder, terrain: Any, sides: int) -> tuple[np.ndarray, list[list[int]]]:
    th = 2 * math.pi * np.arange(sides) / sides
    ring = np.column_stack([o.center[0] + o.radius * np.cos(th), o.center[1] + o.radius * np.sin(th)])
    # exact at the quarter angles (cos/sin round-off would move the bounds by 1e-17 m)
    q = sides // 4
    ring[0] = (o.center[0] + o.radius, o.center[1])
    ring[q] = (o.center[0], o.center[1] + o.radius)
    ring[2 * q] = (o.center[0] - o.radius, o.center[1])
    ring[3 * q] = (o.center[0], o.center[1] - o.radius)
    if terrain is None:
        ground = 0.0
    else:
        ground = float(np.min(terrain.height(np.vstack([ring, np.asarray(o.center)[None, :]]))))
    z0 = min(max(o.z_lo, ground), o.z_hi)
    verts = np.vstack([np.column_stack([ring, np.full(sides, z0)]), np.column_stack([ring, np.full(sides, o.z_hi)])])
    faces = [[k, (k + 1) % sides, sides + (k + 1) % sides, sides + k] for k in range(sides)]
    faces += [list(range(sides)), list(range(sides, 2 * sides))]
    return verts, faces


def obstacle_meshes(obstacles: Any, terrain: Any = None, sides: int = CYLINDER_SIDES) -> list[dict[str, Any]]:
    """Each obstacle as ``{"type", "index", "vertices" (k, 3) m, "faces" (lists of vertex indices)}``.

    Parameters
    ----------
    obstacles : sequence of Box or Cylinder
    terrain : larkit.terrain.Terrain or None
        Where cylinders stand (``None``: the plane ``z = 0``).
    sides : int
        Polygon sides of a cylinder (a multiple of 4).
    """
    if sides < 4 or sides % 4:
        raise ValueError(f"sides: expected a multiple of 4, got {sides}")
    out = []
    for i, o in enumerate(obstacles):
        if isinstance(o, Box):
            verts, faces = _box(o)
            kind = "box"
        elif isinstance(o, Cylinder):
            verts, faces = _cylinder(o, terrain, sides)
            kind = "cylinder"
        else:
            raise TypeError(f"obstacle {i}: expected a Box or a Cylinder, got {type(o).__name__}")
        out.append({"type": kind, "index": i, "vertices": verts, "faces": faces})
    return out


def clip_polygon(poly: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The part of the planar polygon ``poly`` ``(k, 3)`` inside the box ``lo <= x <= hi``.

    Sutherland-Hodgman against the six planes (mplot3d draws beyond its axes' box, so a
    long wall is cut to the view). Returns ``(k', 3)``, empty when nothing is inside.
    """
    pts = np.asarray(poly, dtype=np.float64)
    for axis in range(3):
        for bound, sign in ((lo[axis], 1.0), (hi[axis], -1.0)):
            if len(pts) == 0:
                return pts.reshape(0, 3)
            d = sign * (pts[:, axis] - bound)  # >= 0 inside
            out = []
            for j in range(len(pts)):
                a, b, da, db = pts[j - 1], pts[j], d[j - 1], d[j]
                if db >= 0:
                    if da < 0:
                        out.append(a + (b - a) * (da / (da - db)))
                    out.append(b)
                elif da >= 0:
                    out.append(a + (b - a) * (da / (da - db)))
            pts = np.array(out).reshape(-1, 3)
    return pts
