"""The robot model of the paper's section II: a framework (G, x) with actuator limits.

Conventions (see ``docs/notation.md``): ``positions`` is ``(n, 3)`` float64 in metres,
``edges`` is ``(m, 2)`` int64 of 0-based vertex indices with ``i < j`` not required,
the state vector is vertex-major ``x = positions.reshape(-1)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .errors import InputError
from .tolerances import TOL

__all__ = ["ActuatorLimits", "Robot", "check_edges", "check_positions"]


@dataclass(frozen=True)
class ActuatorLimits:
    """Physical limits shared by every actuator of a robot.

    Attributes
    ----------
    min_length, max_length : float
        Length range of one actuator between joint centres (m), eq. 1.
    diameter : float
        Actuator diameter (m): two actuators that share no joint must stay at least this
        far apart (eq. 2).
    rate_limit : float or None
        Largest ``|L_dot|`` (m/s) an actuator can achieve; ``None`` means unlimited.
    min_angle : float
        Smallest angle (rad) between two actuators meeting at a joint; 0 disables it.
    """

    min_length: float
    max_length: float
    diameter: float
    rate_limit: float | None = None
    min_angle: float = 0.0

    def __post_init__(self) -> None:
        for name in ("min_length", "max_length", "diameter", "min_angle"):
            value = getattr(self, name)
            if not isinstance(value, (int, float, np.floating, np.integer)) or isinstance(value, bool):
                raise InputError(f"actuator.{name}: expected a number, got {value!r}")
            if not np.isfinite(value):
                raise InputError(f"actuator.{name}: must be finite, got {value!r}")
        if self.min_length < 0:
            raise InputError(f"actuator.min_length: must be >= 0, got {self.min_length}")
        if self.min_length >= self.max_length:
            raise InputError(f"actuator: min_length ({self.min_length}) must be < max_length ({self.max_length})")
        if self.diameter < 0:
            raise InputError(f"actuator.diameter: must be >= 0, got {self.diameter}")
        if not 0 <= self.min_angle < np.pi:
            raise InputError(f"actuator.min_angle: must be in [0, pi) rad, got {self.min_angle}")
        if self.rate_limit is not None and not (np.isfinite(self.rate_limit) and self.rate_limit > 0):
            raise InputError(f"actuator.rate_limit: must be a positive number, got {self.rate_limit!r}")


def check_positions(positions: object, where: str = "vertices") -> np.ndarray:
    """Validate and convert vertex positions to a ``(n, 3)`` float64 array."""
    try:
        arr = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: expected an (n, 3) array of numbers ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{where}: expected shape (n, 3), got {arr.shape}")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        i, k = bad[0]
        raise InputError(f"{where}[{i}][{k}]: coordinate is not finite ({arr[i, k]})")
    big = np.argwhere(np.abs(arr) > TOL.max_coordinate)
    if big.size:
        i, k = big[0]
        raise InputError(f"{where}[{i}][{k}]: coordinate {arr[i, k]} exceeds {TOL.max_coordinate:g} m")
    return arr


def check_edges(edges: object, n_vertices: int, where: str = "edges") -> np.ndarray:
    """Validate edges against ``n_vertices``: shape, integer indices, range, loops, duplicates."""
    try:
        raw = np.asarray(edges)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: expected an (m, 2) array of vertex indices ({exc})") from None
    if raw.size == 0:
        raise InputError(f"{where}: a robot needs at least one actuator")
    if raw.ndim != 2 or raw.shape[1] != 2:
        raise InputError(f"{where}: expected shape (m, 2), got {raw.shape}")
    if raw.dtype.kind not in "iu":
        if raw.dtype.kind == "f" and np.all(np.isfinite(raw)) and np.all(raw == np.round(raw)):
            raw = raw.astype(np.int64)
        else:
            bad = next(
                (
                    k
                    for k, e in enumerate(raw.tolist())
                    if not all(isinstance(v, int) and not isinstance(v, bool) for v in e)
                ),
                0,
            )
            raise InputError(f"{where}[{bad}]: vertex indices must be integers, got {raw.tolist()[bad]!r}")
    arr = raw.astype(np.int64)
    out = np.argwhere((arr < 0) | (arr >= n_vertices))
    if out.size:
        k, s = out[0]
        raise InputError(
            f"{where}[{k}]: vertex {arr[k, s]} does not exist (there are {n_vertices} vertices, 0..{n_vertices - 1})"
        )
    loops = np.flatnonzero(arr[:, 0] == arr[:, 1])
    if loops.size:
        k = loops[0]
        raise InputError(f"{where}[{k}]: self loop at vertex {arr[k, 0]}")
    key = np.sort(arr, axis=1)
    _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
    if np.any(counts > 1):
        dup_key = key[first[counts > 1][0]]
        where_dup = np.flatnonzero(np.all(key == dup_key, axis=1))
        raise InputError(
            f"{where}[{where_dup[1]}]: duplicate of {where}[{where_dup[0]}] "
            f"(actuator between vertices {dup_key[0]} and {dup_key[1]})"
        )
    used = np.zeros(n_vertices, dtype=bool)
    used[arr.ravel()] = True
    if not used.all():
        v = int(np.flatnonzero(~used)[0])
        raise InputError(f"vertices[{v}]: isolated vertex (no actuator connects it)")
    return arr


def check_distinct_vertices(positions: np.ndarray, where: str = "vertices") -> None:
    """Reject coincident joints (they make zero-length actuators and an undefined R(x))."""
    from scipy.spatial import cKDTree

    scale = max(1.0, float(np.abs(positions).max()))
    pairs = cKDTree(positions).query_pairs(1e-9 * scale, output_type="ndarray")
    if len(pairs):
        i, j = sorted(pairs[0].tolist())
        raise InputError(f"{where}[{j}]: coincides with {where}[{i}] (two joints cannot share a position)")


@dataclass(frozen=True, eq=False)
class Robot:
    """A linear actuator robot: framework (G, x) plus limits and vertex masses.

    Two robots are equal when their name, limits and arrays are equal (element by element,
    and of the same shape); equal robots hash alike, so a robot can key a cache.

    Attributes
    ----------
    name : str
    positions : ndarray, shape (n, 3)
        Vertex positions (m); the robot's nominal configuration.
    edges : ndarray, shape (m, 2), int64
        Actuator ``k`` joins vertices ``edges[k, 0]`` and ``edges[k, 1]``.
    limits : ActuatorLimits
    masses : ndarray, shape (n,)
        Mass concentrated at each vertex (kg); equal by default.
    """

    name: str
    positions: np.ndarray
    edges: np.ndarray
    limits: ActuatorLimits
    masses: np.ndarray = field(default=None)  # type: ignore[arg-type]  # None means equal masses

    def __post_init__(self) -> None:
        pos = check_positions(self.positions)
        if len(pos) < 2:
            raise InputError("vertices: a robot needs at least two vertices")
        edges = check_edges(self.edges, len(pos))
        check_distinct_vertices(pos)
        if self.masses is None:
            masses = np.ones(len(pos))
        else:
            masses = np.asarray(self.masses, dtype=np.float64)
            if masses.shape != (len(pos),):
                raise InputError(f"masses: expected {len(pos)} values, got shape {masses.shape}")
            bad = np.flatnonzero(~np.isfinite(masses) | (masses <= 0))
            if bad.size:
                raise InputError(f"masses[{bad[0]}]: must be a positive finite number, got {masses[bad[0]]}")
        pos.setflags(write=False)
        edges.setflags(write=False)
        masses.setflags(write=False)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "masses", masses)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Robot):
            return NotImplemented
        return self is other or (
            self.name == other.name
            and self.limits == other.limits
            and all(
                a.shape == b.shape and np.array_equal(a, b)
                for a, b in (
                    (self.positions, other.positions),
                    (self.edges, other.edges),
                    (self.masses, other.masses),
                )
            )
        )

    def __hash__(self) -> int:
        # the arrays are read-only (set in __post_init__), so their bytes are a stable key;
        # + 0.0 folds -0.0 into 0.0, which compare equal
        return hash(
            (
                self.name,
                self.limits,
                self.positions.shape,
                (self.positions + 0.0).tobytes(),
                self.edges.tobytes(),
                (self.masses + 0.0).tobytes(),
            )
        )

    @property
    def n_vertices(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edges.shape[0])

    def with_positions(self, positions: np.ndarray) -> Robot:
        """The same robot in another configuration."""
        return replace(self, positions=np.array(positions, dtype=np.float64))

    def with_limits(self, **changes: Any) -> Robot:
        """The same robot with some actuator limits changed."""
        return replace(self, limits=replace(self.limits, **changes))
