"""The constraint layer's per-actuator and per-joint loops, compiled: lengths and their unit
vectors (eq. 1, a row of R, eq. 5) and joint angles, as in :mod:`larkit.constraints.lengths`
and :mod:`larkit.constraints.angles` (tested equal to 1e-12)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def lengths_units(positions, edges):
    """``(L (m,), u (m, 3))``: actuator lengths (m) and unit vectors ``(p_i - p_j) / L``
    (zero for a zero-length actuator)."""
    m = edges.shape[0]
    L = np.empty(m)
    u = np.empty((m, 3))
    for k in range(m):
        i, j = edges[k, 0], edges[k, 1]
        dx = positions[i, 0] - positions[j, 0]
        dy = positions[i, 1] - positions[j, 1]
        dz = positions[i, 2] - positions[j, 2]
        lk = np.sqrt(dx * dx + dy * dy + dz * dz)
        L[k] = lk
        if lk > 0:
            u[k, 0], u[k, 1], u[k, 2] = dx / lk, dy / lk, dz / lk
        else:
            u[k, 0], u[k, 1], u[k, 2] = 0.0, 0.0, 0.0
    return L, u


@njit(cache=True)
def joint_angles(positions, edges, triples):
    """Angles (rad, ``[0, pi]``) at ``triples[:, 0]`` between actuators ``triples[:, 1:]``:
    ``atan2(|u x w|, u . w)`` with ``u``, ``w`` from the joint to the other ends."""
    k = triples.shape[0]
    out = np.empty(k)
    for r in range(k):
        v = triples[r, 0]
        ea, eb = triples[r, 1], triples[r, 2]
        a = edges[ea, 1] if edges[ea, 0] == v else edges[ea, 0]
        b = edges[eb, 1] if edges[eb, 0] == v else edges[eb, 0]
        ux = positions[a, 0] - positions[v, 0]
        uy = positions[a, 1] - positions[v, 1]
        uz = positions[a, 2] - positions[v, 2]
        wx = positions[b, 0] - positions[v, 0]
        wy = positions[b, 1] - positions[v, 1]
        wz = positions[b, 2] - positions[v, 2]
        cx = uy * wz - uz * wy
        cy = uz * wx - ux * wz
        cz = ux * wy - uy * wx
        out[r] = np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), ux * wx + uy * wy + uz * wz)
    return out
