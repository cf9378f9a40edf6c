"""The constraint layer: every physical constraint ``g(x) >= 0`` with its gradient.

Definition 1 and eq. 1-2 of the paper, the ground of section IV and the minimum joint
angle the paper leaves to future work. See ``docs/feasibility.md``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..model import Robot, check_positions
from ..terrain import Terrain
from ._block import Block, fast_csr
from .angles import angle_block
from .clearance import clearance_block
from .forces import ForceOptions, describe_force, force_block
from .ground import ground_block
from .lengths import length_blocks

__all__ = ["ConstraintKind", "ConstraintOptions", "ConstraintSet", "evaluate_constraints"]


class ConstraintKind(enum.IntEnum):
    """The constraint classes; ``ConstraintSet.kind`` holds these as int8."""

    MIN_LENGTH = 0
    MAX_LENGTH = 1
    CLEARANCE = 2
    GROUND = 3
    ANGLE = 4
    FORCE = 5


@dataclass(frozen=True)
class ConstraintOptions:
    """Which constraints to evaluate.

    Attributes
    ----------
    ground : bool
        ``z >= terrain(x, y)`` for every vertex.
    terrain : Terrain or None
        ``None``: the flat plane ``z = 0``.
    clearance : bool
        Eq. 2 between every pair of actuators sharing no joint: ``d - diameter >= 0``.
    min_angle : float or None
        Smallest angle (rad) between two actuators meeting at a joint; ``None`` takes
        ``robot.limits.min_angle``; 0 disables the angle constraints.
    forces : ForceOptions or None
        Static force constraints (limits, friction, contact pressure,
        :mod:`larkit.constraints.forces`); ``None`` (default) keeps none.
    """

    ground: bool = True
    terrain: Terrain | None = None
    clearance: bool = True
    min_angle: float | None = None
    forces: ForceOptions | None = None


@dataclass(frozen=True)
class ConstraintSet:
    """Constraint values and their Jacobian at one configuration.

    Attributes
    ----------
    values : ndarray (k,)
        ``g(x)``; ``>= 0`` satisfied; metres (radians for ANGLE, dimensionless for FORCE).
    jacobian : scipy.sparse.csr_matrix (k, 3n)
        ``dg/dx`` in the vertex-major state ordering.
    kind : ndarray (k,) int8
        :class:`ConstraintKind` of each row.
    members : ndarray (k, 3) int64
        MIN/MAX_LENGTH ``(edge, -1, -1)``; CLEARANCE ``(edge_a, edge_b, -1)``;
        GROUND ``(vertex, -1, -1)``; ANGLE ``(vertex, edge_a, edge_b)``; FORCE
        ``(quantity, edge or vertex, facet)`` (see :mod:`larkit.constraints.forces`).
    edges : ndarray (m, 2) int64 or None
        The robot's actuators, so :meth:`describe` can name their vertices.
    """

    values: np.ndarray
    jacobian: sp.csr_matrix
    kind: np.ndarray
    members: np.ndarray
    edges: np.ndarray | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return int(self.values.shape[0])

    def _edge(self, k: int) -> str:
        if self.edges is None:
            return f"{k}"
        return f"{k} ({self.edges[k, 0]}-{self.edges[k, 1]})"

    def describe(self, i: int) -> str:
        """A line naming constraint ``i``, e.g. ``"clearance actuators 3 (0-5) and 17 (8-9)"``."""
        kind = ConstraintKind(int(self.kind[i]))
        a, b, c = (int(v) for v in self.members[i])
        if kind is ConstraintKind.MIN_LENGTH:
            return f"min length actuator {self._edge(a)}"
        if kind is ConstraintKind.MAX_LENGTH:
            return f"max length actuator {self._edge(a)}"
        if kind is ConstraintKind.CLEARANCE:
            return f"clearance actuators {self._edge(a)} and {self._edge(b)}"
        if kind is ConstraintKind.GROUND:
            return f"ground vertex {a}"
        if kind is ConstraintKind.FORCE:
            return describe_force(self.members[i], self._edge)
        return f"angle at vertex {a} between actuators {self._edge(b)} and {self._edge(c)}"

    def of_kind(self, kind: ConstraintKind) -> np.ndarray:
        """Row indices of the constraints of one kind."""
        return np.flatnonzero(self.kind == int(kind))

    def violated(self, atol: float = 0.0) -> np.ndarray:
        """Row indices with ``g < -atol``."""
        return np.flatnonzero(self.values < -atol)

    def min_by_kind(self) -> dict[ConstraintKind, tuple[float, int]]:
        """For each kind present, the smallest value and its row."""
        out: dict[ConstraintKind, tuple[float, int]] = {}
        for kind in ConstraintKind:
            rows = self.of_kind(kind)
            if rows.size:
                i = int(rows[np.argmin(self.values[rows])])
                out[kind] = (float(self.values[i]), i)
        return out


def _assemble(blocks: list[tuple[ConstraintKind, Block]], n_state: int, edges: np.ndarray) -> ConstraintSet:
    values = np.concatenate([b.values for _, b in blocks]) if blocks else np.zeros(0)
    kind = (
        np.concatenate([np.full(b.values.shape[0], int(k), dtype=np.int8) for k, b in blocks])
        if blocks
        else np.zeros(0, np.int8)
    )
    members = np.concatenate([b.members for _, b in blocks]) if blocks else np.zeros((0, 3), np.int64)
    if not blocks:
        return ConstraintSet(values, sp.csr_matrix((0, n_state)), kind, members, edges)
    # CSR from the blocks' fixed-width rows directly (a COO detour costs more than the
    # constraints themselves on small robots); sum_duplicates sorts the columns and adds
    # repeated ones, as the COO conversion did.
    counts = np.concatenate([np.full(b.cols.shape[0], b.cols.shape[1], dtype=np.int64) for _, b in blocks])
    indptr = np.zeros(counts.size + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    indices = np.concatenate([b.cols.ravel() for _, b in blocks])
    data = np.concatenate([b.vals.ravel() for _, b in blocks]).astype(np.float64, copy=False)
    J = fast_csr(data, indices, indptr, (counts.size, n_state))
    J.sum_duplicates()
    return ConstraintSet(values, J, kind, members, edges)


def evaluate_constraints(
    robot: Robot,
    positions: np.ndarray,
    options: ConstraintOptions = ConstraintOptions(),
    *,
    within: float = np.inf,
) -> ConstraintSet:
    """Evaluate every constraint of Definition 1 (and the ground, and joint angles) at ``positions``.

    Parameters
    ----------
    robot : Robot
        Graph and limits; its own ``positions`` are not used.
    positions : array_like (n, 3), metres
    options : ConstraintOptions
    within : float
        Keep only constraints with ``g < within`` (metres or radians); the clearance
        broad phase uses the same threshold, so only pairs closer than
        ``diameter + within`` are computed exactly. ``inf`` (the default) evaluates every
        pair of actuators sharing no joint, which costs ``O(m^2)``: pass a finite value
        on large robots.

    Returns
    -------
    ConstraintSet
        Rows ordered by kind (MIN_LENGTH, MAX_LENGTH, CLEARANCE, GROUND, ANGLE), within a
        kind by actuator, pair, vertex.

    Raises
    ------
    InputError
        ``positions`` has the wrong shape or non-finite entries, or ``within`` is NaN.
    """
    pos = check_positions(positions, "positions")
    if pos.shape[0] != robot.n_vertices:
        raise InputError(f"positions: expected {robot.n_vertices} vertices, got {pos.shape[0]}")
    if options.terrain is not None and not isinstance(options.terrain, Terrain):
        raise InputError(f"options.terrain: expected a larkit.terrain.Terrain, got {type(options.terrain).__name__}")
    within = float(within)
    if np.isnan(within):
        raise InputError("within: must be a number or inf, got nan")
    lim = robot.limits
    edges = robot.edges
    blocks: list[tuple[ConstraintKind, Block]] = []
    lo, hi = length_blocks(pos, edges, lim.min_length, lim.max_length)
    blocks += [(ConstraintKind.MIN_LENGTH, lo), (ConstraintKind.MAX_LENGTH, hi)]
    if options.clearance:
        blocks.append((ConstraintKind.CLEARANCE, clearance_block(pos, edges, lim.diameter, within)))
    if options.ground:
        blocks.append((ConstraintKind.GROUND, ground_block(pos, options.terrain)))
    min_angle = lim.min_angle if options.min_angle is None else float(options.min_angle)
    if not (np.isfinite(min_angle) and 0 <= min_angle < np.pi):
        raise InputError(f"min_angle: must be in [0, pi) rad, got {min_angle}")
    if min_angle > 0:
        blocks.append((ConstraintKind.ANGLE, angle_block(pos, edges, min_angle, within)))
    if options.forces is not None:
        blocks.append((ConstraintKind.FORCE, force_block(robot, pos, options.forces, options.terrain, within)))
    if np.isfinite(within):
        blocks = [(k, b.take(np.flatnonzero(b.values < within))) for k, b in blocks]
    return _assemble(blocks, 3 * robot.n_vertices, edges)
