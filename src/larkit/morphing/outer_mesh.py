"""The outer mesh M_o = (K_o, x_o) of paper §V-A: the triangulated convex hull of the start.

Every robot vertex on the boundary of the convex hull of the initial configuration is an
outer vertex, including vertices inside a planar hull facet or on a hull edge (Qhull alone
would drop those, leaving them outside the mesh and unattracted by the target). Each
planar facet is triangulated over all of its vertices (2-D Delaunay in the facet's plane)
and every triangle is oriented so that its normal ``(p1 - p0) x (p2 - p0)`` points out of
the hull. The faces hold *robot* vertex indices and stay fixed while the robot morphs,
so the shape may become non-convex.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, Delaunay, QhullError

from ..errors import InputError

__all__ = ["OuterMesh", "is_closed_manifold", "outer_mesh"]

#: Points within this fraction of the bounding diagonal of a hull facet's plane lie on it.
_PLANE_RTOL = 1e-9


@dataclass(frozen=True)
class OuterMesh:
    """Outer vertices and faces of a robot, fixed through a morph.

    Attributes
    ----------
    vertices : ndarray, shape (n_o,), int64
        Robot vertex indices on the hull, ascending.
    faces : ndarray, shape (f, 3), int64
        Triangles as robot vertex indices, outward oriented in the initial configuration.
    n_robot_vertices : int
        ``n`` of the robot (the width of B is ``3 n``).
    """

    vertices: np.ndarray
    faces: np.ndarray
    n_robot_vertices: int

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])


def is_closed_manifold(faces: np.ndarray) -> bool:
    """True when every directed edge of ``faces`` appears once and its reverse once.

    That is a closed, consistently oriented 2-manifold triangle mesh.
    """
    f = np.asarray(faces, dtype=np.int64)
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    uniq, counts = np.unique(directed, axis=0, return_counts=True)
    if np.any(counts != 1):
        return False
    rev = directed[:, ::-1]
    key = lambda e: e[:, 0] * (int(f.max()) + 1) + e[:, 1]  # noqa: E731
    return bool(np.array_equal(np.sort(key(uniq)), np.sort(key(rev))))


def _facet_groups(hull: ConvexHull, tol: float) -> list[np.ndarray]:
    """Indices of hull simplices grouped by the plane they lie in."""
    eq = hull.equations  # (s, 4): unit outward normal, offset
    groups: list[np.ndarray] = []
    unassigned = np.ones(len(eq), dtype=bool)
    for s in range(len(eq)):  # once per morph over a few hundred facets: not a hot path
        if not unassigned[s]:
            continue
        same = unassigned & (np.abs(eq[:, :3] @ eq[s, :3] - 1.0) < 1e-9) & (np.abs(eq[:, 3] - eq[s, 3]) < tol)
        unassigned &= ~same
        groups.append(np.flatnonzero(same))
    return groups


def outer_mesh(positions: np.ndarray) -> OuterMesh:
    """Outer vertices and triangulated hull facets of a configuration (paper §V-A).

    Parameters
    ----------
    positions : ndarray, shape (n, 3)
        The robot's initial configuration (m).

    Returns
    -------
    OuterMesh

    Raises
    ------
    InputError
        If the configuration is flat (all vertices in one plane: the hull has no volume).
    """
    pos = np.asarray(positions, dtype=np.float64)
    n = len(pos)
    try:
        hull = ConvexHull(pos)
    except (QhullError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(
            f"robot: its {n} vertices span no volume, so it has no outer surface to morph ({first})"
        ) from None
    diag = float(np.linalg.norm(np.ptp(pos, axis=0)))
    tol = _PLANE_RTOL * diag
    faces: list[np.ndarray] = []
    for group in _facet_groups(hull, tol):
        normal = hull.equations[group[0], :3]
        offset = hull.equations[group[0], 3]
        on_plane = np.flatnonzero(np.abs(pos @ normal + offset) <= tol)
        if len(on_plane) == 3:
            tris = on_plane[None, :]
        else:
            # orthonormal basis (u, v) of the facet's plane, 2-D Delaunay of its points
            u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
            u /= np.linalg.norm(u)
            v = np.cross(normal, u)
            uv = pos[on_plane] @ np.column_stack([u, v])
            tris = on_plane[Delaunay(uv).simplices]
        p = pos[tris]
        cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        area2 = cross @ normal
        keep = np.abs(area2) > tol * diag  # drop slivers of collinear boundary points
        tris = tris[keep]
        flip = area2[keep] < 0
        tris[flip] = tris[flip][:, ::-1]
        faces.append(tris)
    F = np.vstack(faces).astype(np.int64)
    if not is_closed_manifold(F):
        # Rounding left a crack between facets: fall back to Qhull's own triangles (only
        # the hull's corner vertices are outer then), which are closed by construction.
        F = hull.simplices.astype(np.int64).copy()
        p = pos[F]
        cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        flip = np.einsum("ij,ij->i", cross, hull.equations[:, :3]) < 0
        F[flip] = F[flip][:, ::-1]
    # a canonical order (by sorted vertex triple) makes the mesh independent of Qhull's
    F = F[np.lexsort(np.sort(F, axis=1).T[::-1])]
    verts = np.unique(F)
    F.setflags(write=False)
    verts.setflags(write=False)
    return OuterMesh(vertices=verts, faces=F, n_robot_vertices=n)
