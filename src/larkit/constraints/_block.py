"""A block of constraints of one kind with a fixed number of Jacobian entries per row."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Block", "vertex_cols"]


@dataclass(frozen=True)
class Block:
    """Constraints of one kind: values, members and a row-wise sparse Jacobian.

    Attributes
    ----------
    values : ndarray (k,)
    members : ndarray (k, 3) int64
    cols : ndarray (k, c) int64
        Columns (indices into the vertex-major state) of row ``i``'s nonzeros.
    vals : ndarray (k, c)
        The Jacobian entries; repeated columns in a row add up.
    """

    values: np.ndarray
    members: np.ndarray
    cols: np.ndarray
    vals: np.ndarray

    def take(self, keep: np.ndarray) -> Block:
        return Block(self.values[keep], self.members[keep], self.cols[keep], self.vals[keep])


def vertex_cols(vertices: np.ndarray) -> np.ndarray:
    """Columns ``(k, 3 * v)`` of the x, y, z coordinates of each row's vertices ``(k, v)``."""
    v = np.asarray(vertices, dtype=np.int64)
    return (3 * v[:, :, None] + np.arange(3)).reshape(v.shape[0], 3 * v.shape[1])
