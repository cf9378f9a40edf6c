"""Exact distance between line segments, vectorised over pairs, with its gradient (eq. 2).

For segments ``P(s) = p + s (q - p)`` and ``Q(t) = r + t (w - r)``, ``s, t in [0, 1]``,
the squared distance ``f(s, t) = |P(s) - Q(t)|^2`` is a convex quadratic on the unit
square. Its minimum is either the unconstrained stationary point (when it lies in the
square) or on one of the square's four sides, where it is a clamped 1-D projection. We
evaluate all five candidates and keep the smallest: every candidate is a feasible
``(s, t)``, so the result is never below the true minimum, and one candidate is the true
minimiser, so it is exact up to round-off in every case (parallel, crossing, degenerate
segments, endpoint against interior) without case analysis on tolerances.

Gradient (envelope theorem): with ``n = (P(s*) - Q(t*)) / d`` the unit vector between
the closest points, ``dd/dp = (1 - s*) n``, ``dd/dq = s* n``, ``dd/dr = -(1 - t*) n``,
``dd/dw = -t* n``. Where the closest points are not unique (parallel overlapping
segments) ``d`` is not differentiable; we take the middle of the overlap, whose gradient
is the average of the one-sided extremes. Where ``d = 0`` (touching or crossing) we take
``n`` along ``(q - p) x (w - r)`` (the direction that separates crossing segments), or
any unit vector normal to the segments when they are parallel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import kernels

__all__ = ["SegmentDistance", "segment_distance"]

# Squared lengths below this fraction of the larger squared length count as a point, and
# a Gram determinant below this fraction of a*e counts as parallel. Both only choose
# among feasible candidates or a gradient tie-break: the distance stays exact.
_REL_EPS = 1e-14


@dataclass(frozen=True)
class SegmentDistance:
    """Distances between pairs of segments with their closest points.

    Attributes
    ----------
    distance : ndarray (k,), metres
    s, t : ndarray (k,)
        Parameters of the closest points on the first and second segments.
    normal : ndarray (k, 3)
        Unit vector from the second segment's closest point to the first's (a chosen
        unit vector where the distance is 0).
    """

    distance: np.ndarray
    s: np.ndarray
    t: np.ndarray
    normal: np.ndarray

    def gradient(self) -> np.ndarray:
        """``dd/d(p, q, r, w)``, shape ``(k, 12)``: blocks of 3 for each endpoint."""
        n = self.normal
        s = self.s[:, None]
        t = self.t[:, None]
        return np.concatenate([(1 - s) * n, s * n, -(1 - t) * n, -t * n], axis=1)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def _clamp01(v: np.ndarray) -> np.ndarray:
    return np.clip(v, 0.0, 1.0)


def _unit_perpendicular(v: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each row of ``v`` (any unit vector for a zero row)."""
    axis = np.zeros_like(v)
    axis[np.arange(v.shape[0]), np.argmin(np.abs(v), axis=1)] = 1.0
    c = np.cross(v, axis)
    norm = np.linalg.norm(c, axis=1)
    c[norm == 0] = (0.0, 0.0, 1.0)
    norm[norm == 0] = 1.0
    return c / norm[:, None]


def segment_distance(p: np.ndarray, q: np.ndarray, r: np.ndarray, w: np.ndarray) -> SegmentDistance:
    """Distance between segments ``[p_i, q_i]`` and ``[r_i, w_i]`` for each row ``i`` (eq. 2).

    Parameters
    ----------
    p, q, r, w : ndarray (k, 3), metres

    Returns
    -------
    SegmentDistance
    """
    p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
    q = np.asarray(q, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(r, dtype=np.float64).reshape(-1, 3)
    w = np.asarray(w, dtype=np.float64).reshape(-1, 3)
    if kernels.enabled():
        from ..kernels import _segments

        return SegmentDistance(*_segments.segment_distance(p, q, r, w))
    return _segment_distance_numpy(p, q, r, w)


def _segment_distance_numpy(p: np.ndarray, q: np.ndarray, r: np.ndarray, w: np.ndarray) -> SegmentDistance:
    """The numpy reference of :func:`segment_distance` (rows ``(k, 3)`` of float64)."""
    d1 = q - p
    d2 = w - r
    d0 = p - r
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    b = _dot(d1, d2)
    c = _dot(d1, d0)
    f = _dot(d2, d0)
    scale = np.maximum(np.maximum(a, e), np.finfo(float).tiny)
    pt1 = a <= _REL_EPS * scale  # first segment is a point
    pt2 = e <= _REL_EPS * scale
    a_safe = np.where(pt1, 1.0, a)
    e_safe = np.where(pt2, 1.0, e)

    def t_of(s: np.ndarray) -> np.ndarray:  # best t for a given s
        return np.where(pt2, 0.0, _clamp01((b * s + f) / e_safe))

    def s_of(t: np.ndarray) -> np.ndarray:  # best s for a given t
        return np.where(pt1, 0.0, _clamp01((b * t - c) / a_safe))

    zeros = np.zeros_like(a)
    ones = np.ones_like(a)
    denom = a * e - b * b
    parallel = denom <= _REL_EPS * a * e
    with np.errstate(invalid="ignore", divide="ignore"):
        s_int = _clamp01(np.where(parallel | pt1 | pt2, 0.0, (b * f - c * e) / np.where(denom > 0, denom, 1.0)))
    t_int = t_of(s_int)
    s_int = s_of(t_int)
    # Squared distance of every candidate: |d0 + s d1 - t d2|^2, computed from vectors
    # (not from the expanded quadratic, which cancels badly for nearly touching segments),
    # one coordinate at a time (1-D temporaries are much faster than (5, k, 3) ones).
    cols = [(d0[:, i].copy(), d1[:, i].copy(), d2[:, i].copy()) for i in range(3)]

    def sqdist(s: np.ndarray, t: np.ndarray) -> np.ndarray:
        out = np.zeros_like(s)
        for x0, x1, x2 in cols:
            v = x0 + s * x1 - t * x2
            out += v * v
        return out

    s, t = s_int, t_int
    best_sq = sqdist(s, t)
    for cs, ct in ((zeros, t_of(zeros)), (ones, t_of(ones)), (s_of(zeros), zeros), (s_of(ones), ones)):
        sq = sqdist(cs, ct)
        better = sq < best_sq
        best_sq = np.where(better, sq, best_sq)
        s = np.where(better, cs, s)
        t = np.where(better, ct, t)

    # Parallel segments that overlap along their common direction: closest points are
    # not unique; take the middle of the overlap (a sound gradient, see module notes).
    lo = np.minimum(-c, b - c) / a_safe
    hi = np.maximum(-c, b - c) / a_safe
    lo = np.maximum(lo, 0.0)
    hi = np.minimum(hi, 1.0)
    overlap = parallel & ~pt1 & ~pt2 & (hi > lo)
    if np.any(overlap):
        s_mid = 0.5 * (lo + hi)
        s = np.where(overlap, s_mid, s)
        t = np.where(overlap, t_of(s_mid), t)

    # The distance is the best candidate's (exact); the normal comes from the chosen
    # closest points, which differ from the best candidate only in the overlap case.
    dist = np.sqrt(best_sq)
    diff = d0 + s[:, None] * d1 - t[:, None] * d2
    dn = np.sqrt(_dot(diff, diff))
    with np.errstate(invalid="ignore", divide="ignore"):
        normal = diff / dn[:, None]
    touching = ~(dn > 0)
    if np.any(touching):
        cr = np.cross(d1[touching], d2[touching])
        crn = np.linalg.norm(cr, axis=1)
        ok = crn > np.sqrt(_REL_EPS) * np.sqrt(a[touching] * e[touching])
        fallback = _unit_perpendicular(np.where(pt1[touching, None], d2[touching], d1[touching]))
        with np.errstate(invalid="ignore", divide="ignore"):
            normal[touching] = np.where(ok[:, None], cr / np.where(ok, crn, 1.0)[:, None], fallback)
    return SegmentDistance(dist, s, t, normal)
