"""Quasi-static rolling (paper section IV).

When the centre of mass's ground projection leaves the support polygon, the robot tips
over as a rigid body about the support edge nearest the centre of mass, until the next
vertex touches the ground; this repeats until the centre of mass is supported.

The pivot axis:

* an edge of the support polygon (k >= 3 corners), or the segment of a two-corner
  support when the centre of mass projects beside it: the line through the edge's two
  contact vertices;
* a single contact, or the end of a segment the centre of mass lies beyond: the
  horizontal line through that contact perpendicular to the centre of mass's horizontal
  offset from it.

The axis is oriented so that a positive rotation lowers the centre of mass (gravity does
positive work). The landing angle of each vertex is the first angle at which it crosses
the ground going down: in closed form on a plane (flat ground, a slope), where the
signed height along the rotation is ``c0 + A cos(theta) + B sin(theta)``; by a fine scan
and Brent's method on any other height field.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import LarkitError
from ..kinematics import centre_of_mass
from ..tolerances import TOL
from .contacts import SupportPolygon, contact_vertices, height_above_ground, support_polygon

__all__ = [
    "Pivot",
    "RollError",
    "RollResult",
    "choose_pivot",
    "landing_angle_numeric",
    "landing_angles_plane",
    "roll_until_supported",
    "rotate_about_axis",
    "settle",
]

#: Vertices closer than this to the pivot axis (m) are on it and do not move.
_AXIS_ATOL = 1e-9
#: Scan resolution of the landing search on a non-planar terrain: a vertex at radius r
#: can graze below the ground between two samples by at most r * dtheta**2 / 8 (7e-8 m
#: for r = 1 m), below the contact tolerance.
_SCAN_POINTS = 4097


class RollError(LarkitError):
    """No vertex lands within half a turn, or the rolls do not bring the centre of mass inside."""


@dataclass(frozen=True)
class Pivot:
    """A rolling axis.

    Attributes
    ----------
    point : ndarray (3,)
        A point on the axis (m): the first contact vertex.
    axis : ndarray (3,)
        Unit direction; a positive rotation about it (right hand) lowers the centre of mass.
    vertices : tuple of int
        The one or two contact vertices defining the axis.
    """

    point: np.ndarray
    axis: np.ndarray
    vertices: tuple[int, ...]


@dataclass(frozen=True)
class RollResult:
    """Outcome of :func:`roll_until_supported`.

    Attributes
    ----------
    positions : ndarray (n, 3)
        Configuration after the rolls (the input when none was needed).
    angles : tuple of float
        Angle of each rigid rotation (rad), in order.
    pivots : tuple of Pivot
    contacts : ndarray of int
        Contacts of the final configuration.
    frames : tuple of ndarray (n, 3)
        The configuration after each roll, in order (the last is ``positions``): a
        trajectory records each roll as its own frame.
    """

    positions: np.ndarray
    angles: tuple[float, ...] = ()
    pivots: tuple[Pivot, ...] = field(default_factory=tuple)
    contacts: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    frames: tuple[np.ndarray, ...] = ()

    @property
    def rolled(self) -> bool:
        return len(self.angles) > 0

    @property
    def n_rolls(self) -> int:
        return len(self.angles)


def rotate_about_axis(positions: np.ndarray, point: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotate ``positions`` ``(n, 3)`` rigidly by ``angle`` (rad) about the line ``point + s axis``.

    Rodrigues' formula; ``axis`` must be a unit vector.
    """
    r = np.asarray(positions, dtype=np.float64) - point
    c, s = np.cos(angle), np.sin(angle)
    return point + r * c + np.cross(axis, r) * s + np.outer(r @ axis, axis) * (1.0 - c)


def choose_pivot(positions: np.ndarray, com: np.ndarray, polygon: SupportPolygon) -> Pivot:
    """The axis to roll about for a centre of mass ``com`` ``(3,)`` outside ``polygon``.

    The support edge nearest the centre of mass's projection; when the nearest point is a
    corner shared by two edges, the edge the centre of mass is farther beyond (so the
    rotation lowers it). A single contact, or the end of a two-corner segment the centre of
    mass lies beyond, pivots about the horizontal line through it perpendicular to the
    horizontal offset.
    """
    c = np.asarray(com, dtype=np.float64)[:2]
    corner: int | None = None
    if polygon.k == 1:
        corner = 0
    else:
        dist, t, outward = polygon.edge_distances(c)
        dmin = float(dist.min())
        # Ties (the nearest point is a shared corner) resolved by the outward distance.
        near = np.flatnonzero(dist <= dmin + 1e-12 * max(1.0, dmin))
        e = int(near[np.argmax(outward[near])])
        if polygon.k == 2 and (t[e] <= 0.0 or t[e] >= 1.0):
            corner = 0 if t[e] <= 0.0 else 1
        else:
            i, j = polygon.edges()[e]
            a, b = positions[polygon.vertices[i]], positions[polygon.vertices[j]]
            u = (b - a) / np.linalg.norm(b - a)
            if np.cross(u, np.asarray(com) - a)[2] > 0:
                u = -u
            return Pivot(a.copy(), u, (int(polygon.vertices[i]), int(polygon.vertices[j])))
    v = int(polygon.vertices[corner])
    p = positions[v]
    offset = c - p[:2]
    norm = float(np.hypot(*offset))
    if norm == 0.0:
        raise RollError(f"choose_pivot: the centre of mass is above contact vertex {v}: no direction to roll")
    n = np.array([offset[0] / norm, offset[1] / norm, 0.0])
    return Pivot(p.copy(), np.cross([0.0, 0.0, 1.0], n), (v,))


def _plane_of(terrain: object | None) -> tuple[np.ndarray, float] | None:
    """``(normal, offset)`` with ``normal . p - offset = 0`` on the ground, if it is a plane."""
    from ..terrain import FlatGround, Slope

    if terrain is None:
        return np.array([0.0, 0.0, 1.0]), 0.0
    if isinstance(terrain, FlatGround):
        return np.array([0.0, 0.0, 1.0]), float(terrain.z0)
    if isinstance(terrain, Slope):
        gx, gy = terrain.gradient_xy
        return np.array([-gx, -gy, 1.0]), float(terrain.z0)
    return None


def landing_angles_plane(
    positions: np.ndarray, pivot: Pivot, normal: np.ndarray | None = None, offset: float = 0.0
) -> np.ndarray:
    """Angle (rad, in ``(0, 2 pi)``) at which each vertex crosses the plane going down.

    Along the rotation the signed height ``s(theta) = normal . p(theta) - offset`` of a
    vertex is ``c0 + A cos(theta) + B sin(theta)``; with ``rho = hypot(A, B)``,
    ``phi = atan2(B, A)``, its roots are ``phi -+ arccos(-c0 / rho)`` and the downward
    crossing (``s' < 0``) is ``phi + arccos(-c0 / rho)``.

    Returns
    -------
    ndarray (n,)
        ``inf`` for vertices on the axis and those that never reach the plane.
    """
    normal = np.array([0.0, 0.0, 1.0]) if normal is None else np.asarray(normal, dtype=np.float64)
    u, a = pivot.axis, pivot.point
    r = np.asarray(positions, dtype=np.float64) - a
    along = r @ u
    r_perp = r - np.outer(along, u)
    c0 = (normal @ a - offset) + along * (normal @ u)
    A = r_perp @ normal
    B = np.cross(u, r_perp) @ normal
    rho = np.hypot(A, B)
    D = -c0
    radius = np.linalg.norm(r_perp, axis=1)
    ok = (radius > _AXIS_ATOL) & (np.abs(D) <= rho) & (rho > 0)
    out = np.full(len(r), np.inf)
    phi = np.arctan2(B[ok], A[ok])
    out[ok] = np.mod(phi + np.arccos(np.clip(D[ok] / rho[ok], -1.0, 1.0)), 2.0 * np.pi)
    return out


def landing_angle_numeric(
    positions: np.ndarray, pivot: Pivot, terrain: object | None, *, max_angle: float = np.pi, scan: int = _SCAN_POINTS
) -> tuple[float, int]:
    """Smallest angle in ``(0, max_angle]`` at which some vertex crosses the terrain going down.

    A scan of ``scan`` angles brackets each vertex's first downward crossing (a sample at
    or below the ground after one above it); Brent's method refines the earliest
    brackets to round-off. Works on any height field, also as an independent check of
    :func:`landing_angles_plane`.

    Returns
    -------
    angle : float
        ``inf`` if no vertex lands.
    vertex : int
        The vertex landing first (-1 if none).
    """
    import scipy.optimize  # only for non-planar terrain

    pos = np.asarray(positions, dtype=np.float64)
    r = pos - pivot.point
    radius = np.linalg.norm(r - np.outer(r @ pivot.axis, pivot.axis), axis=1)
    movers = np.flatnonzero(radius > _AXIS_ATOL)
    theta = np.linspace(0.0, max_angle, scan)
    c, s = np.cos(theta)[:, None, None], np.sin(theta)[:, None, None]
    rm = r[movers]
    ur = np.cross(pivot.axis, rm)
    axial = np.outer(rm @ pivot.axis, pivot.axis)
    p = pivot.point + rm * c + ur * s + axial * (1.0 - c)  # (scan, k, 3)
    f = height_above_ground(p.reshape(-1, 3), terrain).reshape(len(theta), len(movers))
    down = (f[1:] <= 0.0) & (f[:-1] > 0.0)
    has = down.any(axis=0)
    if not has.any():
        return float(np.inf), -1
    first = np.where(has, np.argmax(down, axis=0), len(theta))
    j = int(first.min())

    def height_at(angle: float, k: int) -> float:
        q = rotate_about_axis(pos[movers[k] : movers[k] + 1], pivot.point, pivot.axis, angle)
        return float(height_above_ground(q, terrain)[0])

    best, who = np.inf, -1
    for k in np.flatnonzero(first == j):  # the few vertices sharing the earliest bracket
        root = scipy.optimize.brentq(height_at, theta[j], theta[j + 1], args=(int(k),), xtol=1e-15, rtol=1e-15)
        if root < best:
            best, who = float(root), int(movers[k])
    return best, who


def _landing(positions: np.ndarray, pivot: Pivot, terrain: object | None) -> tuple[float, int]:
    plane = _plane_of(terrain)
    if plane is None:
        return landing_angle_numeric(positions, pivot, terrain)
    angles = landing_angles_plane(positions, pivot, *plane)
    k = int(np.argmin(angles))
    return float(angles[k]), k


def roll_until_supported(
    positions: np.ndarray,
    masses: np.ndarray,
    terrain: object | None = None,
    *,
    atol: float = TOL.contact_atol,
    max_rolls: int = 64,
) -> RollResult:
    """Roll the robot rigidly until its centre of mass projects into the support polygon.

    Each roll rotates about :func:`choose_pivot`'s axis by the smallest angle that brings
    another vertex to the ground (several may land at once: every vertex within ``atol``
    of the ground afterwards is a contact). A centre of mass on the polygon's boundary
    (within ``atol``) counts as supported.

    Parameters
    ----------
    positions : ndarray (n, 3)
        Configuration with at least one vertex within ``atol`` of the ground (m).
    masses : ndarray (n,)
    terrain : larkit.terrain.Terrain or None
        ``None``: the plane ``z = 0``.

    Raises
    ------
    RollError
        No vertex touches the ground, no vertex lands within half a turn, or
        ``max_rolls`` rolls leave the centre of mass outside.
    """
    pos = np.array(positions, dtype=np.float64)
    angles: list[float] = []
    pivots: list[Pivot] = []
    frames: list[np.ndarray] = []
    for _ in range(max_rolls + 1):
        contacts = contact_vertices(pos, terrain, atol)
        if contacts.size == 0:
            raise RollError("roll: no vertex is on the ground")
        polygon = support_polygon(pos, contacts)
        com = centre_of_mass(pos, masses)
        if polygon.contains(com[:2], atol):
            return RollResult(pos, tuple(angles), tuple(pivots), contacts, tuple(frames))
        if len(angles) == max_rolls:
            break
        pivot = choose_pivot(pos, com, polygon)
        angle, _ = _landing(pos, pivot, terrain)
        if not np.isfinite(angle) or angle > np.pi:
            raise RollError(f"roll about vertices {pivot.vertices}: no vertex lands within half a turn")
        pos = rotate_about_axis(pos, pivot.point, pivot.axis, angle)
        frames.append(pos)
        angles.append(angle)
        pivots.append(pivot)
    raise RollError(f"roll: the centre of mass is still unsupported after {max_rolls} rolls")


def settle(
    positions: np.ndarray, masses: np.ndarray, terrain: object | None = None, *, atol: float = TOL.contact_atol
) -> RollResult:
    """Put a configuration on the terrain: translate it vertically until its lowest vertex
    touches, then roll until it is supported (a robot placed on a slope tips onto a face).
    """
    pos = np.array(positions, dtype=np.float64)
    pos[:, 2] -= float(np.min(height_above_ground(pos, terrain)))
    return roll_until_supported(pos, masses, terrain, atol=atol)
