"""Re-evaluate a known subset of constraints at another configuration (the step's inner loop).

:func:`larkit.constraints.evaluate_constraints` runs the broad phase over every actuator
pair; inside one step the step only needs the constraints that were near their bound at
the start (the others are certified by a motion bound, see :mod:`larkit.step`), so it
evaluates those rows directly with the constraint layer's own primitives. ANGLE rows are
not handled here: a step with joint-angle constraints re-evaluates everything.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..constraints import ConstraintKind, ConstraintSet, segment_distance
from ..constraints._block import fast_csr
from ..constraints.obstacles import Obstacle, pair_values
from ..model import Robot
from ..terrain import Terrain

__all__ = ["evaluate_subset"]


def evaluate_subset(
    robot: Robot,
    cs: ConstraintSet,
    positions: np.ndarray,
    terrain: Terrain | None,
    obstacles: tuple[Obstacle, ...] = (),
) -> tuple[np.ndarray, sp.csr_matrix]:
    """Values ``(k,)`` and Jacobian ``(k, 3n)`` at ``positions`` of the rows of ``cs``.

    Parameters
    ----------
    robot : Robot
    cs : ConstraintSet
        Rows to evaluate (kinds MIN_LENGTH, MAX_LENGTH, CLEARANCE, GROUND, OBSTACLE).
    positions : ndarray (n, 3), metres
    terrain : Terrain or None
    obstacles : tuple of Box or Cylinder
        The obstacles OBSTACLE rows refer to.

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
    cols = np.zeros((k, 12), dtype=np.int64)
    vals = np.zeros((k, 12))
    kind = cs.kind
    mem = cs.members
    if np.any(kind == int(ConstraintKind.ANGLE)):
        raise ValueError("evaluate_subset: ANGLE rows are not supported")
    three = np.arange(3)

    lengthish = np.flatnonzero((kind == int(ConstraintKind.MIN_LENGTH)) | (kind == int(ConstraintKind.MAX_LENGTH)))
    if lengthish.size:
        e = edges[mem[lengthish, 0]]
        d = positions[e[:, 0]] - positions[e[:, 1]]
        L = np.sqrt(np.einsum("ij,ij->i", d, d))
        u = d / L[:, None]
        is_min = kind[lengthish] == int(ConstraintKind.MIN_LENGTH)
        sign = np.where(is_min, 1.0, -1.0)
        values[lengthish] = np.where(is_min, L - lim.min_length, lim.max_length - L)
        cols[lengthish, :3] = 3 * e[:, :1] + three
        cols[lengthish, 3:6] = 3 * e[:, 1:] + three
        cols[lengthish, 6:] = cols[lengthish, :1]  # zero padding on a used column
        vals[lengthish, :3] = sign[:, None] * u
        vals[lengthish, 3:6] = -sign[:, None] * u

    ground = np.flatnonzero(kind == int(ConstraintKind.GROUND))
    if ground.size:
        v = mem[ground, 0]
        p = positions[v]
        grad = np.zeros((ground.size, 3))
        grad[:, 2] = 1.0
        if terrain is None:
            values[ground] = p[:, 2]
        else:
            values[ground] = p[:, 2] - np.asarray(terrain.height(p[:, :2]), dtype=np.float64)
            grad[:, :2] = -np.asarray(terrain.gradient(p[:, :2]), dtype=np.float64)
        cols[ground, :3] = 3 * v[:, None] + three
        cols[ground, 3:] = cols[ground, :1]
        vals[ground, :3] = grad

    clear = np.flatnonzero(kind == int(ConstraintKind.CLEARANCE))
    if clear.size:
        ea = edges[mem[clear, 0]]
        eb = edges[mem[clear, 1]]
        sd = segment_distance(positions[ea[:, 0]], positions[ea[:, 1]], positions[eb[:, 0]], positions[eb[:, 1]])
        values[clear] = sd.distance - lim.diameter
        verts = np.concatenate([ea, eb], axis=1)
        cols[clear] = (3 * verts[:, :, None] + three).reshape(-1, 12)
        vals[clear] = sd.gradient()

    obst = np.flatnonzero(kind == int(ConstraintKind.OBSTACLE))
    if obst.size:
        if not obstacles:
            raise ValueError("evaluate_subset: OBSTACLE rows need the obstacles")
        e = edges[mem[obst, 0]]
        values[obst], vals[obst, :6] = pair_values(positions, edges, obstacles, mem[obst, :2], lim.diameter)
        cols[obst, :3] = 3 * e[:, :1] + three
        cols[obst, 3:6] = 3 * e[:, 1:] + three
        cols[obst, 6:] = cols[obst, :1]

    # CSR directly (12 entries a row); sum_duplicates merges the zero padding and sorts the
    # columns, as the COO conversion did (tested equal)
    J = fast_csr(vals.ravel(), cols.ravel(), np.arange(0, 12 * k + 1, 12), (k, 3 * n))
    J.sum_duplicates()
    return values, J
