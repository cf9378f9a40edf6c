"""Broad phase for actuator clearance: the pairs that can be closer than a threshold.

Each actuator ``k`` lies in the ball of centre ``c_k`` (its midpoint) and radius ``h_k``
(half its length). For two actuators, every pair of points is at least
``|c_a - c_b| - h_a - h_b`` apart, so a pair whose segment distance is below ``thr`` has
``|c_a - c_b| < h_a + h_b + thr``. We ask a k-d tree (scipy's ``cKDTree``) for all
midpoint pairs within ``2 max(h) + thr`` and keep those passing the per-pair test. No pair
closer than ``thr`` is dropped (the test is a proven lower bound, with a round-off slack
added); on a lattice of bounded density the number of candidates and the cost grow
linearly with the number of actuators.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["all_pairs", "candidate_pairs", "disjoint_mask", "iter_all_pairs"]


def disjoint_mask(edges: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """``(k,)`` bool: the two actuators of each pair share no joint (eq. 2 applies)."""
    ea = edges[pairs[:, 0]]
    eb = edges[pairs[:, 1]]
    share = (ea[:, :1] == eb).any(axis=1) | (ea[:, 1:] == eb).any(axis=1)
    return ~share


def iter_all_pairs(edges: np.ndarray, chunk: int = 500_000) -> Iterator[np.ndarray]:
    """All pairs ``a < b`` of actuators sharing no joint, in chunks of about ``chunk`` rows."""
    m = edges.shape[0]
    start = 0
    while start < m - 1:
        # rows start..stop-1 pair with everything after them; size ~ (stop-start) * m
        rows = max(1, chunk // max(m - start, 1))
        stop = min(m - 1, start + rows)
        a, b = [], []
        for i in range(start, stop):  # loop over row blocks of the upper triangle, not pairs
            j = np.arange(i + 1, m)
            a.append(np.full(j.shape, i))
            b.append(j)
        pairs = np.stack([np.concatenate(a), np.concatenate(b)], axis=1).astype(np.int64)
        yield pairs[disjoint_mask(edges, pairs)]
        start = stop


def all_pairs(edges: np.ndarray) -> np.ndarray:
    """All pairs ``(k, 2)``, ``a < b``, of actuators sharing no joint (``O(m^2)`` memory)."""
    chunks = list(iter_all_pairs(edges))
    return np.concatenate(chunks) if chunks else np.zeros((0, 2), dtype=np.int64)


def candidate_pairs(positions: np.ndarray, edges: np.ndarray, threshold: float) -> np.ndarray:
    """Pairs of actuators sharing no joint whose distance may be below ``threshold``.

    Parameters
    ----------
    positions : ndarray (n, 3), metres
    edges : ndarray (m, 2) int
    threshold : float, metres
        ``inf`` returns every pair sharing no joint.

    Returns
    -------
    pairs : ndarray (k, 2) int64
        ``a < b``, sorted; a superset of the pairs with segment distance ``< threshold``.
    """
    if not np.isfinite(threshold):
        return all_pairs(edges)
    if threshold < 0 or edges.shape[0] < 2:
        return np.zeros((0, 2), dtype=np.int64)
    pa = positions[edges[:, 0]]
    pb = positions[edges[:, 1]]
    centre = 0.5 * (pa + pb)
    half = 0.5 * np.linalg.norm(pb - pa, axis=1)
    # Round-off slack: the computed midpoints, half-lengths and the tree's distances are
    # each off by a few ulps of the coordinates' magnitude.
    slack = 1e-12 * (1.0 + float(np.max(np.abs(positions))))
    radius = 2.0 * float(half.max()) + threshold + slack
    tree = cKDTree(centre)
    pairs = tree.query_pairs(radius, output_type="ndarray").astype(np.int64)
    if pairs.shape[0] == 0:
        return pairs.reshape(0, 2)
    pairs.sort(axis=1)
    gap = np.linalg.norm(centre[pairs[:, 0]] - centre[pairs[:, 1]], axis=1)
    keep = (gap <= half[pairs[:, 0]] + half[pairs[:, 1]] + threshold + slack) & disjoint_mask(edges, pairs)
    pairs = pairs[keep]
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order]
