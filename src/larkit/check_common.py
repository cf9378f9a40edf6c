"""Primitives of the independent checker shared by its frame checks (:mod:`larkit.check`) and
its checks between frames (:mod:`larkit.check_between`): the per-class result and the actuator
pair search. Kept apart so that neither module imports the other."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["ClassResult", "point_segment_distance", "segment_pair_distance"]

#: Robots with at most this many actuator pairs per frame are checked on all pairs.
_ALL_PAIRS_MAX = 200_000


@dataclass(frozen=True)
class ClassResult:
    """The worst value of one constraint class over a trajectory.

    Attributes
    ----------
    name : str
        ``min_length``, ``max_length``, ``clearance``, ``ground``, ``angle`` or ``rate_limit``.
    worst : float
        Smallest ``g`` over all frames (m; rad for angle; m/s for rate_limit). For
        clearance on a large robot, when no pair comes within the search radius, the
        radius itself (a lower bound) and ``where`` says so.
    frame : int
        Frame of the worst value.
    members : tuple of int
        Actuators (or vertex, actuators for angle; vertex for ground) involved.
    where : str
        A readable description of the members.
    ok : bool
        ``worst >= -atol``.
    n_violations : int
        Number of (frame, constraint) values below ``-atol``.
    unit : str
    """

    name: str
    worst: float
    frame: int
    members: tuple[int, ...]
    where: str
    ok: bool
    n_violations: int
    unit: str = "m"


def _disjoint_pairs(edges: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ea, eb = edges[a], edges[b]
    return (ea[:, 0] != eb[:, 0]) & (ea[:, 0] != eb[:, 1]) & (ea[:, 1] != eb[:, 0]) & (ea[:, 1] != eb[:, 1])


def _near_pairs(pos: np.ndarray, edges: np.ndarray, radius: float) -> np.ndarray:
    """Actuator pairs ``(k, 2)`` that may be closer than ``radius``: a k-d tree over points
    sampled along every actuator at most ``h`` apart, so every point of an actuator is
    within ``h/2`` of a sample; two actuators closer than ``radius`` have samples closer
    than ``radius + h``."""
    pa, pb = pos[edges[:, 0]], pos[edges[:, 1]]
    length = np.linalg.norm(pb - pa, axis=1)
    h = max(float(np.median(length)) / 2.0, 1e-9)
    k = np.maximum(np.ceil(length / h).astype(np.int64), 1)  # pieces per actuator
    owner = np.repeat(np.arange(edges.shape[0]), k + 1)
    # sample j of actuator e sits at parameter j / k[e], j = 0..k[e]
    starts = np.concatenate([[0], np.cumsum(k + 1)[:-1]])
    idx = np.arange(owner.shape[0]) - np.repeat(starts, k + 1)
    frac = idx / np.repeat(k, k + 1)
    pts = pa[owner] + frac[:, None] * (pb - pa)[owner]
    pairs = cKDTree(pts).query_pairs(radius + h * (1 + 1e-9), output_type="ndarray")
    a, b = owner[pairs[:, 0]], owner[pairs[:, 1]]
    a, b = np.minimum(a, b), np.maximum(a, b)
    keep = a != b
    key = np.unique(a[keep] * edges.shape[0] + b[keep])
    a, b = key // edges.shape[0], key % edges.shape[0]
    sel = _disjoint_pairs(edges, a, b)
    return np.stack([a[sel], b[sel]], axis=1)


def point_segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance ``(k,)`` from points ``x`` to segments ``[a, b]``, all ``(k, 3)``."""
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    num = np.einsum("ij,ij->i", x - a, ab)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    u = np.clip(u, 0.0, 1.0)
    return np.linalg.norm(x - (a + u[:, None] * ab), axis=1)


def segment_pair_distance(p: np.ndarray, q: np.ndarray, r: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Distance ``(k,)`` between segments ``[p, q]`` and ``[r, w]``.

    The minimum of a convex function over the square ``[0, 1]^2`` of segment
    parameters is at its interior stationary point or on the square's boundary, and the
    boundary minimum is the smallest of the four endpoint-to-segment distances.
    """
    d = np.minimum(
        np.minimum(point_segment_distance(p, r, w), point_segment_distance(q, r, w)),
        np.minimum(point_segment_distance(r, p, q), point_segment_distance(w, p, q)),
    )
    u, v, w0 = q - p, w - r, p - r
    a = np.einsum("ij,ij->i", u, u)
    b = np.einsum("ij,ij->i", u, v)
    c = np.einsum("ij,ij->i", v, v)
    dd = np.einsum("ij,ij->i", u, w0)
    e = np.einsum("ij,ij->i", v, w0)
    det = a * c - b * b
    ok = det > 0  # nearly parallel too: the candidate below is only ever a true distance, min-ed with d
    with np.errstate(invalid="ignore", divide="ignore"):
        sden = np.where(ok, det, 1.0)
        s = (b * e - c * dd) / sden
        # t from s, the foot of p + s u on the second line (c > 0 where ok): Cramer's t has an
        # error of its own, which for nearly parallel segments leaves the valley of closest
        # pairs (1 m segments at 4e-6 rad: 1.4e-6 m too far); s's error moves along it
        t = (b * s + e) / np.where(ok, c, 1.0)
    inside = ok & (s > 0) & (s < 1) & (t > 0) & (t < 1)
    if np.any(inside):
        gap = w0[inside] + s[inside, None] * u[inside] - t[inside, None] * v[inside]
        d[inside] = np.minimum(d[inside], np.linalg.norm(gap, axis=1))
    return d


def _incident_angle_triples(edges: np.ndarray, n: int) -> np.ndarray:
    """``(vertex, edge_a, edge_b, other_a, other_b)`` for each pair of actuators at a vertex."""
    by_vertex: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for k, (i, j) in enumerate(edges.tolist()):  # one-off set-up per robot, not per frame
        by_vertex[i].append((k, j))
        by_vertex[j].append((k, i))
    rows = [
        (v, ka, kb, oa, ob)
        for v, inc in enumerate(by_vertex)
        for x, (ka, oa) in enumerate(inc)
        for (kb, ob) in inc[x + 1 :]
    ]
    return np.array(rows, dtype=np.int64).reshape(-1, 5)
