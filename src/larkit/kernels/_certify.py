"""The between-steps certification's closed-form parts, compiled (as in
:func:`larkit.step.certify.certify_segment` and :func:`~larkit.step.certify.motion_bounds`,
tested equal to 1e-12)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def length_extremes(p0, dp, edges):
    """Along ``p0 + t dp``, ``t in [0, 1]``: ``(t_min, L_min, L_max)`` of every actuator.

    ``|a + t b|^2`` is a convex quadratic in ``t`` (``a`` the actuator's vector at ``t = 0``,
    ``b`` its change): the minimum at the clamped stationary point, the maximum at an end.
    """
    m = edges.shape[0]
    ts = np.empty(m)
    lmin = np.empty(m)
    lmax = np.empty(m)
    for k in range(m):
        i, j = edges[k, 0], edges[k, 1]
        ax = p0[i, 0] - p0[j, 0]
        ay = p0[i, 1] - p0[j, 1]
        az = p0[i, 2] - p0[j, 2]
        bx = dp[i, 0] - dp[j, 0]
        by = dp[i, 1] - dp[j, 1]
        bz = dp[i, 2] - dp[j, 2]
        bb = bx * bx + by * by + bz * bz
        t = 0.0
        if bb > 0:
            t = min(max(-(ax * bx + ay * by + az * bz) / bb, 0.0), 1.0)
        ts[k] = t
        x, y, z = ax + t * bx, ay + t * by, az + t * bz
        lmin[k] = np.sqrt(x * x + y * y + z * z)
        l0 = np.sqrt(ax * ax + ay * ay + az * az)
        x, y, z = ax + bx, ay + by, az + bz
        lmax[k] = max(l0, np.sqrt(x * x + y * y + z * z))
    return ts, lmin, lmax


@njit(cache=True)
def motion_bounds(d, lip):
    """``(relative, ground)`` bounds (m) of the displacements ``d (n, 3)``: twice the largest
    distance from the centre of their bounding box, and ``max |dz| + lip |dxy|``."""
    n = d.shape[0]
    if n == 0:
        return 0.0, 0.0
    c = np.empty(3)
    for j in range(3):
        lo, hi = d[0, j], d[0, j]
        for i in range(1, n):
            lo = min(lo, d[i, j])
            hi = max(hi, d[i, j])
        c[j] = 0.5 * (hi + lo)
    rel = 0.0
    ground = 0.0
    for i in range(n):
        x, y, z = d[i, 0] - c[0], d[i, 1] - c[1], d[i, 2] - c[2]
        r = np.sqrt(x * x + y * y + z * z)
        g = abs(d[i, 2]) + lip * np.sqrt(d[i, 0] * d[i, 0] + d[i, 1] * d[i, 1])
        if r > rel or r != r:  # a NaN is kept once seen, as numpy's max
            rel = r
        if g > ground or g != g:
            ground = g
    return 2.0 * rel, ground
