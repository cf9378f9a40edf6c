"""Minimum joint angle: ``g = angle - min_angle >= 0`` (radians) for each pair of actuators
meeting at a vertex.

The paper names this constraint as future work (section II). It keeps actuators that
share a joint from folding onto each other, where eq. 2 does not apply because they
touch at the joint by construction. Off when ``min_angle == 0`` (the default of
``ActuatorLimits``).
"""

from __future__ import annotations

import numpy as np

from .. import kernels
from ._block import Block, vertex_cols
from .segments import _unit_perpendicular

__all__ = ["angle_block", "incident_pairs", "joint_angles"]


def incident_pairs(edges: np.ndarray, n_vertices: int | None = None) -> np.ndarray:
    """Every ``(vertex, edge_a, edge_b)`` with ``edge_a < edge_b`` both incident to ``vertex``.

    Returns
    -------
    ndarray (k, 3) int64, ``k = sum_v deg(v) (deg(v) - 1) / 2``, sorted by vertex.
    """
    m = edges.shape[0]
    vert = np.concatenate([edges[:, 0], edges[:, 1]]).astype(np.int64)
    edge = np.concatenate([np.arange(m), np.arange(m)]).astype(np.int64)
    order = np.lexsort((edge, vert))
    vs, es = vert[order], edge[order]
    idx = np.arange(vs.shape[0])
    n_after = np.searchsorted(vs, vs, side="right") - idx - 1
    total = int(n_after.sum())
    first = np.repeat(idx, n_after)
    offset = np.arange(total) - np.repeat(np.cumsum(n_after) - n_after, n_after)
    second = first + 1 + offset
    return np.stack([vs[first], es[first], es[second]], axis=1)


_CACHE: dict[bytes, np.ndarray] = {}


def _cached_incident_pairs(edges: np.ndarray) -> np.ndarray:
    """:func:`incident_pairs`, remembered for the last few graphs (a robot's edges never change)."""
    key = edges.shape[0].to_bytes(8, "little") + np.ascontiguousarray(edges, dtype=np.int64).tobytes()
    hit = _CACHE.get(key)
    if hit is None:
        if len(_CACHE) >= 8:
            _CACHE.pop(next(iter(_CACHE)))
        hit = _CACHE[key] = incident_pairs(edges)
        hit.setflags(write=False)
    return hit


def _other_end(edges: np.ndarray, e: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.where(edges[e, 0] == v, edges[e, 1], edges[e, 0])


def joint_angles(positions: np.ndarray, edges: np.ndarray, triples: np.ndarray) -> np.ndarray:
    """Angles (rad, in ``[0, pi]``) at ``triples[:, 0]`` between actuators ``triples[:, 1:]``."""
    if kernels.enabled():
        from ..kernels import _constraints

        return _constraints.joint_angles(
            np.ascontiguousarray(positions, dtype=np.float64),
            np.ascontiguousarray(edges, dtype=np.int64),
            np.ascontiguousarray(triples, dtype=np.int64),
        )
    v = triples[:, 0]
    u = positions[_other_end(edges, triples[:, 1], v)] - positions[v]
    w = positions[_other_end(edges, triples[:, 2], v)] - positions[v]
    return np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w))


def angle_block(positions: np.ndarray, edges: np.ndarray, min_angle: float, within: float = np.inf) -> Block:
    """Joint angle constraints ``theta - min_angle`` (those ``< within``) with their gradients.

    With ``u``, ``w`` the actuators' vectors from the joint and ``theta = atan2(|u x w|,
    u . w)``: ``dtheta/du = -e_u / |u|`` where ``e_u`` is the unit vector normal to ``u``
    in the plane of ``u, w``, pointing towards ``w`` (and symmetrically for ``w``); the
    joint gets minus their sum. Where ``u`` and ``w`` are parallel and ``theta = 0`` we
    pick a normal ``e`` to ``u`` and open the angle along it (``e_u = e``, ``e_w = -e``);
    at ``theta = pi`` (a maximum, far from the bound) the gradient is set to zero. A
    zero-length actuator gives ``theta = 0`` with zero gradient (its length constraint
    is the one that can fix it).
    """
    triples = _cached_incident_pairs(edges)
    v = triples[:, 0]
    oa = _other_end(edges, triples[:, 1], v)
    ob = _other_end(edges, triples[:, 2], v)
    theta = joint_angles(positions, edges, triples)
    if np.isfinite(within):  # gradients only for the rows kept
        keep = np.flatnonzero(theta - min_angle < within)
        triples, v, oa, ob, theta = triples[keep], v[keep], oa[keep], ob[keep], theta[keep]
    u = positions[oa] - positions[v]
    w = positions[ob] - positions[v]
    lu = np.linalg.norm(u, axis=1)
    lw = np.linalg.norm(w, axis=1)
    good = (lu > 0) & (lw > 0)
    theta = np.where(good, theta, 0.0)
    uh = u / np.where(good, lu, 1.0)[:, None]
    wh = w / np.where(good, lw, 1.0)[:, None]
    cos = np.einsum("ij,ij->i", uh, wh)
    eu = wh - cos[:, None] * uh
    ew = uh - cos[:, None] * wh
    nu = np.linalg.norm(eu, axis=1)
    nw = np.linalg.norm(ew, axis=1)
    degenerate = (nu <= 1e-12) | (nw <= 1e-12)
    eu = eu / np.where(degenerate, 1.0, nu)[:, None]
    ew = ew / np.where(degenerate, 1.0, nw)[:, None]
    if np.any(degenerate):
        e = _unit_perpendicular(uh[degenerate])
        closed = (cos[degenerate] > 0)[:, None]
        eu[degenerate] = np.where(closed, e, 0.0)
        ew[degenerate] = np.where(closed, -e, 0.0)
    du = np.where(good[:, None], -eu / np.where(good, lu, 1.0)[:, None], 0.0)
    dw = np.where(good[:, None], -ew / np.where(good, lw, 1.0)[:, None], 0.0)
    vals = np.concatenate([-(du + dw), du, dw], axis=1)
    return Block(theta - min_angle, triples, vertex_cols(np.stack([v, oa, ob], axis=1)), vals)
