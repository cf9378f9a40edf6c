"""Actuator length limits (eq. 1): ``g = L - L_min >= 0`` and ``g = L_max - L >= 0`` (metres).

The paper writes eq. 1 on squared lengths; the constraint here is on the length itself so
that ``g`` is in metres like every other constraint and the same tolerance applies.
"""

from __future__ import annotations

import numpy as np

from .. import kernels
from ._block import Block, vertex_cols

__all__ = ["length_blocks"]


def length_blocks(
    positions: np.ndarray, edges: np.ndarray, min_length: float, max_length: float
) -> tuple[Block, Block]:
    """Minimum and maximum length constraints, one row per actuator of each.

    Parameters
    ----------
    positions : ndarray (n, 3), metres
    edges : ndarray (m, 2) int
    min_length, max_length : float, metres

    Returns
    -------
    (min_block, max_block) : Block, Block
        ``min_block.values = L - min_length``, ``max_block.values = max_length - L``;
        gradient of ``L`` for actuator ``(i, j)`` is ``u`` at vertex ``i`` and ``-u`` at
        ``j`` with ``u = (p_i - p_j) / L`` (a row of R, eq. 5). A zero-length actuator
        gets ``u = 0`` (no direction is preferred).
    """
    m = edges.shape[0]
    if kernels.enabled():
        from ..kernels import _constraints

        pos = np.ascontiguousarray(positions, dtype=np.float64)
        L, u = _constraints.lengths_units(pos, np.ascontiguousarray(edges, dtype=np.int64))
    else:
        diff = positions[edges[:, 0]] - positions[edges[:, 1]]
        L = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(L[:, None] > 0, diff / L[:, None], 0.0)
    cols = vertex_cols(edges)
    grad = np.concatenate([u, -u], axis=1)
    members = np.full((m, 3), -1, dtype=np.int64)
    members[:, 0] = np.arange(m)
    return (
        Block(L - min_length, members, cols, grad),
        Block(max_length - L, members.copy(), cols.copy(), -grad),
    )
