"""Actuator clearance (eq. 2): ``g = d_ab - diameter >= 0`` for actuators sharing no joint."""

from __future__ import annotations

import numpy as np

from ._block import Block, vertex_cols
from .broadphase import candidate_pairs, iter_all_pairs
from .segments import SegmentDistance, segment_distance

__all__ = ["clearance_block", "min_clearance", "pair_block"]


def pair_block(
    positions: np.ndarray, edges: np.ndarray, pairs: np.ndarray, diameter: float, within: float = np.inf
) -> Block:
    """Clearance constraints for the given actuator pairs ``(k, 2)``, those ``< within``.

    Returns
    -------
    Block
        values ``d - diameter`` (m); members ``(a, b, -1)``; gradient of the segment
        distance w.r.t. the 4 endpoints (see :mod:`.segments`), computed for the rows kept.
    """
    ea = np.take(edges, pairs[:, 0], axis=0)
    eb = np.take(edges, pairs[:, 1], axis=0)
    sd = segment_distance(*(np.take(positions, v, axis=0) for v in (ea[:, 0], ea[:, 1], eb[:, 0], eb[:, 1])))
    values = sd.distance - diameter
    if np.isfinite(within):
        keep = np.flatnonzero(values < within)
        pairs, ea, eb, values = pairs[keep], ea[keep], eb[keep], values[keep]
        sd = SegmentDistance(sd.distance[keep], sd.s[keep], sd.t[keep], sd.normal[keep])
    members = np.full((pairs.shape[0], 3), -1, dtype=np.int64)
    members[:, :2] = pairs
    cols = vertex_cols(np.concatenate([ea, eb], axis=1))
    return Block(values, members, cols, sd.gradient())


def clearance_block(
    positions: np.ndarray, edges: np.ndarray, diameter: float, within: float = np.inf, *, broadphase: bool = True
) -> Block:
    """Clearance constraints with ``g < within`` (all pairs when ``within`` is inf).

    Parameters
    ----------
    positions : ndarray (n, 3), metres
    edges : ndarray (m, 2) int
    diameter : float, metres
    within : float
        Keep constraints with ``d - diameter < within``.
    broadphase : bool
        ``False`` computes every pair exactly and filters (the reference the broad phase
        is tested and benchmarked against).
    """
    if broadphase and np.isfinite(within):
        pairs = candidate_pairs(positions, edges, diameter + within)
        return pair_block(positions, edges, pairs, diameter, within)
    parts = []  # all pairs, in chunks to bound memory
    for pairs in iter_all_pairs(edges, chunk=200_000):
        parts.append(pair_block(positions, edges, pairs, diameter, within))
    if not parts:
        return pair_block(positions, edges, np.zeros((0, 2), dtype=np.int64), diameter)
    return Block(
        np.concatenate([b.values for b in parts]),
        np.concatenate([b.members for b in parts]),
        np.concatenate([b.cols for b in parts]),
        np.concatenate([b.vals for b in parts]),
    )


def min_clearance(positions: np.ndarray, edges: np.ndarray, diameter: float) -> float:
    """Smallest distance (m) between actuators sharing no joint at one configuration.

    The one per-frame clearance of larkit (the controller's record, the figures): near
    pairs first (the broad phase at 1 m of clearance), every pair only when none is that
    near. ``inf`` when no two actuators are disjoint. (``larkit.check`` keeps its own,
    deliberately independent copy.)

    Parameters
    ----------
    positions : ndarray (n, 3), metres
    edges : ndarray (m, 2) int
    diameter : float, metres
    """
    for within in (1.0, np.inf):
        values = clearance_block(positions, edges, diameter, within).values
        if values.size:
            return float(values.min() + diameter)
    return float("inf")
