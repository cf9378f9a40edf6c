"""Re-evaluate known constraint rows at another configuration (the motion step's inner loop).

:func:`~larkit.constraints.evaluate_constraints` runs the broad phase over every actuator
pair; inside one step only the rows near their bound at the start are needed (the others
are certified by a motion bound, see :mod:`larkit.step`). :func:`evaluate_subset`
evaluates those rows with the same blocks as the full evaluation (``length_blocks``,
``ground_block``, ``pair_block``), so both share one formula per kind, zero-length guard
included. ANGLE rows are not handled: a step with joint-angle constraints re-evaluates
everything.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..model import Robot
from ..terrain import Terrain
from ._block import fast_csr, vertex_cols
from ._core import ConstraintKind, ConstraintSet
from .clearance import pair_block
from .ground import ground_block
from .lengths import length_blocks

__all__ = ["evaluate_subset"]


def evaluate_subset(
    robot: Robot, cs: ConstraintSet, positions: np.ndarray, terrain: Terrain | None
) -> tuple[np.ndarray, sp.csr_matrix]:
    """Values ``(k,)`` and Jacobian ``(k, 3n)`` at ``positions`` of the rows of ``cs``.

    Parameters
    ----------
    robot : Robot
    cs : ConstraintSet
        Rows to evaluate (kinds MIN_LENGTH, MAX_LENGTH, CLEARANCE, GROUND), in any order.
    positions : ndarray (n, 3), metres
    terrain : Terrain or None

    Returns
    -------
    values : ndarray (k,)
        ``g`` of each row (m), as :func:`~larkit.constraints.evaluate_constraints` gives it.
    jacobian : scipy.sparse.csr_matrix (k, 3n)

    Raises
    ------
    ValueError
        ``cs`` holds ANGLE rows (the caller re-evaluates everything instead).
    """
    k = len(cs)
    n = positions.shape[0]
    lim = robot.limits
    edges = robot.edges
    values = np.zeros(k)
    cols = np.zeros((k, 12), dtype=np.int64)  # 12 columns a row, short rows padded (zeros on a used column)
    vals = np.zeros((k, 12))
    kind, mem = cs.kind, cs.members
    if np.any(kind == int(ConstraintKind.ANGLE)):
        raise ValueError("evaluate_subset: ANGLE rows are not supported")

    def put(rows: np.ndarray, v: np.ndarray, c: np.ndarray, jv: np.ndarray) -> None:
        w = c.shape[1]
        values[rows] = v
        cols[rows, :w] = c
        cols[rows, w:] = c[:, :1]
        vals[rows, :w] = jv

    for which, take in ((ConstraintKind.MIN_LENGTH, 0), (ConstraintKind.MAX_LENGTH, 1)):
        rows = np.flatnonzero(kind == int(which))
        if rows.size:
            block = length_blocks(positions, edges[mem[rows, 0]], lim.min_length, lim.max_length)[take]
            put(rows, block.values, block.cols, block.vals)
    rows = np.flatnonzero(kind == int(ConstraintKind.GROUND))
    if rows.size:
        v = mem[rows, 0]
        block = ground_block(positions[v], terrain)
        put(rows, block.values, vertex_cols(v[:, None]), block.vals)
    rows = np.flatnonzero(kind == int(ConstraintKind.CLEARANCE))
    if rows.size:
        block = pair_block(positions, edges, mem[rows, :2], lim.diameter)
        put(rows, block.values, block.cols, block.vals)
    # CSR directly (12 entries a row); sum_duplicates merges the zero padding and sorts the columns
    J = fast_csr(vals.ravel(), cols.ravel(), np.arange(0, 12 * k + 1, 12), (k, 3 * n))
    J.sum_duplicates()
    return values, J
