"""The ground: ``g = z - h(x, y) >= 0`` for every vertex (metres); flat ground ``g = z``."""

from __future__ import annotations

import numpy as np

from ..terrain import Terrain
from ._block import Block, vertex_cols

__all__ = ["ground_block"]


def ground_block(positions: np.ndarray, terrain: Terrain | None) -> Block:
    """One ground constraint per vertex.

    Parameters
    ----------
    positions : ndarray (n, 3), metres
    terrain : Terrain or None
        ``None`` is the plane ``z = 0``.

    Returns
    -------
    Block
        values ``z_i - h(x_i, y_i)``; gradient ``(-dh/dx, -dh/dy, 1)`` at vertex ``i``.
    """
    n = positions.shape[0]
    grad = np.zeros((n, 3))
    grad[:, 2] = 1.0
    if terrain is None:
        values = positions[:, 2].copy()
    else:
        xy = positions[:, :2]
        values = positions[:, 2] - np.asarray(terrain.height(xy), dtype=np.float64)
        grad[:, :2] = -np.asarray(terrain.gradient(xy), dtype=np.float64)
    members = np.full((n, 3), -1, dtype=np.int64)
    members[:, 0] = np.arange(n)
    return Block(values, members, vertex_cols(np.arange(n)[:, None]), grad)
