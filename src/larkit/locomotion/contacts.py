"""Ground contacts and the support polygon (paper section IV).

A vertex within ``TOL.contact_atol`` of the terrain is in contact. During a motion step
every contact is held in all three coordinates (no slip): the rows of the contact matrix
C of eq. 6. The support polygon is the convex hull of the contacts' ground projections
(``x, y``); quasi-static locomotion keeps the centre of mass's ground projection inside
it, and :mod:`larkit.locomotion.rolling` tips the robot when it leaves.

The hull may be degenerate: one contact (a point), two contacts or several collinear ones
(a segment). :class:`SupportPolygon` handles all three the same way: a signed distance
that is positive strictly inside, zero on the boundary, negative outside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..kinematics import contact_matrix
from ..terrain import contact_vertices, height_above_ground
from ..tolerances import TOL

__all__ = [
    "SupportPolygon",
    "contact_rows",
    "contact_vertices",
    "height_above_ground",
    "support_polygon",
]


def contact_rows(n_vertices: int, contacts: np.ndarray) -> sp.csr_matrix:
    """Contact rows C ``(3c, 3n)`` holding every coordinate of every contact (no slip)."""
    return contact_matrix(n_vertices, np.asarray(contacts, dtype=np.int64), "xyz")


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _hull_order(points: np.ndarray, tol: float) -> np.ndarray:
    """Andrew's monotone chain: indices of the hull's corners, counter-clockwise.

    Collinear and duplicate points are dropped (``tol``: a cross product below
    ``tol * span**2`` counts as collinear), so a set of collinear points gives its two
    extremes and a set of coincident ones a single point.
    """
    order = np.lexsort((points[:, 1], points[:, 0]))
    if len(order) == 1:
        return order
    span = float(np.ptp(points, axis=0).max())
    if span <= tol:
        return order[:1]
    eps = tol * span * span  # the cross product is an area

    def chain(idx: np.ndarray) -> list[int]:
        out: list[int] = []
        for i in idx:  # a handful of contacts: the loop is not a hot path
            while len(out) >= 2 and _cross2(points[out[-1]] - points[out[-2]], points[i] - points[out[-2]]) <= eps:
                out.pop()
            out.append(int(i))
        return out

    lower = chain(order)
    upper = chain(order[::-1])
    hull = lower[:-1] + upper[:-1]
    if len(hull) <= 2:
        # All collinear: the chains hold the two extremes.
        first, last = int(order[0]), int(order[-1])
        return np.array([first, last] if first != last else [first], dtype=np.int64)
    return np.asarray(hull, dtype=np.int64)


@dataclass(frozen=True)
class SupportPolygon:
    """The convex hull of the contacts' ground projections.

    Attributes
    ----------
    vertices : ndarray of int, shape (k,)
        Robot vertices at the hull's corners, counter-clockwise (k = 1: a point, k = 2: a
        segment, k >= 3: a polygon; collinear contacts on an edge are not corners).
    points : ndarray, shape (k, 2)
        Their ground projections ``(x, y)``, metres.
    contacts : ndarray of int, shape (c,)
        Every contact vertex the hull was built from.
    """

    vertices: np.ndarray
    points: np.ndarray
    contacts: np.ndarray

    @property
    def k(self) -> int:
        return int(self.vertices.shape[0])

    def edges(self) -> np.ndarray:
        """Boundary edges ``(e, 2)`` as pairs of positions in :attr:`vertices` (none for a point)."""
        if self.k == 1:
            return np.zeros((0, 2), dtype=np.int64)
        if self.k == 2:
            return np.array([[0, 1]], dtype=np.int64)
        i = np.arange(self.k)
        return np.stack([i, (i + 1) % self.k], axis=1)

    def edge_distances(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distance of ``xy`` ``(2,)`` to each boundary edge, and the nearest points.

        Returns
        -------
        dist : ndarray (e,)
            Euclidean distance to each closed edge segment (m).
        t : ndarray (e,)
            Parameter in [0, 1] of the nearest point along each edge.
        outward : ndarray (e,)
            Signed distance beyond each edge's line (m), positive on the outer side (for
            a segment, the side ``xy`` is on, so it is ``>= 0``).
        """
        xy = np.asarray(xy, dtype=np.float64)
        e = self.edges()
        a, b = self.points[e[:, 0]], self.points[e[:, 1]]
        ab = b - a
        ab2 = np.einsum("ij,ij->i", ab, ab)
        t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / ab2, 0.0, 1.0)
        near = a + t[:, None] * ab
        dist = np.hypot(*(xy - near).T)
        side = _cross2(ab, xy - a) / np.sqrt(ab2)  # > 0 on the left = inside for a CCW polygon
        outward = np.abs(side) if self.k == 2 else -side
        return dist, t, outward

    def signed_distance(self, xy: np.ndarray) -> float:
        """Distance of ``xy`` to the boundary (m): positive inside, zero on it, negative outside.

        A point or a segment has no inside: the value is ``-distance`` (zero on it).
        """
        xy = np.asarray(xy, dtype=np.float64)
        if self.k == 1:
            return -float(np.hypot(*(xy - self.points[0])))
        dist, _, outward = self.edge_distances(xy)
        if self.k >= 3 and np.all(outward <= 0):
            return float(np.min(-outward))
        return -float(np.min(dist))

    def contains(self, xy: np.ndarray, atol: float = TOL.contact_atol) -> bool:
        """Whether ``xy`` lies in the polygon or within ``atol`` (m) of it (on an edge counts)."""
        return self.signed_distance(xy) >= -atol


def support_polygon(positions: np.ndarray, contacts: np.ndarray) -> SupportPolygon:
    """Support polygon of the contacts (indices into ``positions`` ``(n, 3)``).

    Raises
    ------
    ValueError
        No contacts (the robot is not on the ground).
    """
    contacts = np.asarray(contacts, dtype=np.int64)
    if contacts.size == 0:
        raise ValueError("support_polygon: no vertex is in contact with the ground")
    pts = np.asarray(positions, dtype=np.float64)[contacts, :2]
    # Relative tolerance for collinearity: far below the 1e-6 m contact tolerance on
    # lattices of a few metres, far above round-off.
    order = _hull_order(pts, 1e-12)
    return SupportPolygon(contacts[order], pts[order], contacts)
