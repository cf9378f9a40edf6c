"""The broad phase's two lower bounds of the segment distance as one compiled loop.

The same tests as :func:`larkit.constraints.broadphase.candidate_pairs` on a list of
pairs: the bounding spheres' gap (midpoint distance minus both half-lengths), then the
axis-aligned bounding boxes' gap; a pair is kept when both are ``<= lim``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def bounds_keep(positions, edges, a, b, lim):
    """Boolean mask ``(k,)`` of the pairs ``(a[i], b[i])`` that pass both bounds."""
    m = edges.shape[0]
    centre = np.empty((m, 3))
    half = np.empty(m)
    lo = np.empty((m, 3))
    hi = np.empty((m, 3))
    for j in range(m):
        u = positions[edges[j, 0]]
        v = positions[edges[j, 1]]
        sq = 0.0
        for c in range(3):
            centre[j, c] = 0.5 * (u[c] + v[c])
            d = v[c] - u[c]
            sq += d * d
            lo[j, c] = min(u[c], v[c])
            hi[j, c] = max(u[c], v[c])
        half[j] = 0.5 * np.sqrt(sq)
    k = a.shape[0]
    keep = np.zeros(k, dtype=np.bool_)
    lim2 = lim * lim
    for i in range(k):
        ia = a[i]
        ib = b[i]
        sq = 0.0
        for c in range(3):
            d = centre[ia, c] - centre[ib, c]
            sq += d * d
        if np.sqrt(sq) - half[ia] - half[ib] > lim:
            continue
        sq = 0.0
        for c in range(3):
            g = max(max(lo[ib, c] - hi[ia, c], lo[ia, c] - hi[ib, c]), 0.0)
            sq += g * g
        keep[i] = sq <= lim2
    return keep
