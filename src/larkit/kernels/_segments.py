"""Segment distance (eq. 2) and actuator-pair distances as compiled loops.

The same algorithm as :func:`larkit.constraints.segments.segment_distance` (five feasible
candidates of the convex quadratic on the unit square, the middle of a parallel overlap,
the cross-product normal where the segments touch), written per pair with the same
operations in the same order, so the results agree with the numpy reference to round-off
(tested to 1e-12).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Same value and meaning as larkit.constraints.segments._REL_EPS.
_REL_EPS = 1e-14
_TINY = np.finfo(np.float64).tiny


@njit(cache=True)
def _clamp01(v):
    return min(max(v, 0.0), 1.0)


@njit(cache=True)
def _one(p, q, r, w, i, dist, s_out, t_out, normal):
    d1x, d1y, d1z = q[0] - p[0], q[1] - p[1], q[2] - p[2]
    d2x, d2y, d2z = w[0] - r[0], w[1] - r[1], w[2] - r[2]
    d0x, d0y, d0z = p[0] - r[0], p[1] - r[1], p[2] - r[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    b = d1x * d2x + d1y * d2y + d1z * d2z
    c = d1x * d0x + d1y * d0y + d1z * d0z
    f = d2x * d0x + d2y * d0y + d2z * d0z
    scale = max(max(a, e), _TINY)
    pt1 = a <= _REL_EPS * scale
    pt2 = e <= _REL_EPS * scale
    a_safe = 1.0 if pt1 else a
    e_safe = 1.0 if pt2 else e
    denom = a * e - b * b
    parallel = denom <= _REL_EPS * a * e
    if parallel or pt1 or pt2:
        s_int = 0.0
    else:
        s_int = _clamp01((b * f - c * e) / (denom if denom > 0 else 1.0))
    t_int = 0.0 if pt2 else _clamp01((b * s_int + f) / e_safe)
    s_int = 0.0 if pt1 else _clamp01((b * t_int - c) / a_safe)
    vx = d0x + s_int * d1x - t_int * d2x
    vy = d0y + s_int * d1y - t_int * d2y
    vz = d0z + s_int * d1z - t_int * d2z
    best = vx * vx + vy * vy + vz * vz
    s, t = s_int, t_int
    for k in range(4):
        if k == 0:
            cs = 0.0
            ct = 0.0 if pt2 else _clamp01(f / e_safe)
        elif k == 1:
            cs = 1.0
            ct = 0.0 if pt2 else _clamp01((b + f) / e_safe)
        elif k == 2:
            ct = 0.0
            cs = 0.0 if pt1 else _clamp01((-c) / a_safe)
        else:
            ct = 1.0
            cs = 0.0 if pt1 else _clamp01((b - c) / a_safe)
        vx = d0x + cs * d1x - ct * d2x
        vy = d0y + cs * d1y - ct * d2y
        vz = d0z + cs * d1z - ct * d2z
        sq = vx * vx + vy * vy + vz * vz
        if sq < best:
            best, s, t = sq, cs, ct
    lo = max(min(-c, b - c) / a_safe, 0.0)
    hi = min(max(-c, b - c) / a_safe, 1.0)
    if parallel and not pt1 and not pt2 and hi > lo:
        s = 0.5 * (lo + hi)
        t = 0.0 if pt2 else _clamp01((b * s + f) / e_safe)
    dist[i] = np.sqrt(best)
    s_out[i] = s
    t_out[i] = t
    vx = d0x + s * d1x - t * d2x
    vy = d0y + s * d1y - t * d2y
    vz = d0z + s * d1z - t * d2z
    dn = np.sqrt(vx * vx + vy * vy + vz * vz)
    if dn > 0:
        normal[i, 0], normal[i, 1], normal[i, 2] = vx / dn, vy / dn, vz / dn
        return
    # touching or crossing: the direction that separates crossing segments
    cx = d1y * d2z - d1z * d2y
    cy = d1z * d2x - d1x * d2z
    cz = d1x * d2y - d1y * d2x
    crn = np.sqrt(cx * cx + cy * cy + cz * cz)
    if crn > np.sqrt(_REL_EPS) * np.sqrt(a * e):
        normal[i, 0], normal[i, 1], normal[i, 2] = cx / crn, cy / crn, cz / crn
        return
    # parallel (or a point): any unit vector perpendicular to the segment
    if pt1:
        ux, uy, uz = d2x, d2y, d2z
    else:
        ux, uy, uz = d1x, d1y, d1z
    ax, ay, az = abs(ux), abs(uy), abs(uz)
    if ax <= ay and ax <= az:  # argmin: the first smallest
        cx, cy, cz = 0.0, uz, -uy  # u x e_x
    elif ay <= az:
        cx, cy, cz = -uz, 0.0, ux  # u x e_y
    else:
        cx, cy, cz = uy, -ux, 0.0  # u x e_z
    nrm = np.sqrt(cx * cx + cy * cy + cz * cz)
    if nrm == 0:
        cx, cy, cz, nrm = 0.0, 0.0, 1.0, 1.0
    normal[i, 0], normal[i, 1], normal[i, 2] = cx / nrm, cy / nrm, cz / nrm


@njit(cache=True)
def segment_distance(p, q, r, w):
    """Rows ``(k, 3)`` of end points -> ``(distance, s, t, normal)`` (see module notes)."""
    k = p.shape[0]
    dist = np.empty(k)
    s = np.empty(k)
    t = np.empty(k)
    normal = np.empty((k, 3))
    for i in range(k):
        _one(p[i], q[i], r[i], w[i], i, dist, s, t, normal)
    return dist, s, t, normal


@njit(cache=True)
def pair_distance(positions, edges, a, b):
    """Distance between actuators ``a[i]`` and ``b[i]`` (vertex rows of ``positions``)."""
    k = a.shape[0]
    dist = np.empty(k)
    s = np.empty(k)
    t = np.empty(k)
    normal = np.empty((k, 3))
    for i in range(k):
        ea = edges[a[i]]
        eb = edges[b[i]]
        _one(positions[ea[0]], positions[ea[1]], positions[eb[0]], positions[eb[1]], i, dist, s, t, normal)
    return dist, s, t, normal


@njit(cache=True)
def moving_pair_distance(p0, dp, edges, a, b, tt):
    """Distance of actuators ``a[i]``, ``b[i]`` at ``p0 + tt[i] dp`` (the certification's samples)."""
    k = a.shape[0]
    dist = np.empty(k)
    s = np.empty(k)
    t = np.empty(k)
    normal = np.empty((k, 3))
    P = np.empty((4, 3))
    for i in range(k):
        ea = edges[a[i]]
        eb = edges[b[i]]
        v = (ea[0], ea[1], eb[0], eb[1])
        for j in range(4):
            for c in range(3):
                P[j, c] = p0[v[j], c] + tt[i] * dp[v[j], c]
        _one(P[0], P[1], P[2], P[3], i, dist, s, t, normal)
    return dist, s, t, normal
