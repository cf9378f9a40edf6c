"""Terrain height fields ``z = h(x, y)`` for the ground constraint (section IV).

A vertex is above the ground when ``z - h(x, y) >= 0``. Every terrain gives its height
and its gradient (so the constraint can be linearised, eq. 12), a Lipschitz constant of
``h`` (so motion between steps can be certified, see ``larkit.constraints.sweep``) and a
JSON-able spec (so a trajectory can store the terrain it was run on).

Terrains:

* :class:`FlatGround` ``h = z0``;
* :class:`Slope` ``h = z0 + gx x + gy y``;
* :class:`Step` a step of height ``height`` across the line ``u = position`` where
  ``u = (x, y) . direction``, smoothed over a ramp of width ``ramp`` centred on that line
  by the C1 smoothstep ``s(t) = 3 t^2 - 2 t^3``, so the gradient exists everywhere; its
  largest slope is ``1.5 |height| / ramp``;
* :class:`Heightmap` a grid of heights interpolated bilinearly (constant beyond its
  border), with the gradient of the bilinear patch containing each point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .errors import InputError
from .tolerances import TOL

__all__ = [
    "FlatGround",
    "Heightmap",
    "Slope",
    "Step",
    "Terrain",
    "check_xy",
    "contact_vertices",
    "ground_normals",
    "height_above_ground",
    "terrain_from_spec",
]


@runtime_checkable
class Terrain(Protocol):
    """A height field ``z = h(x, y)`` (metres)."""

    def height(self, xy: np.ndarray) -> np.ndarray:
        """Heights ``(k,)`` at points ``xy`` ``(k, 2)``, metres."""
        ...

    def gradient(self, xy: np.ndarray) -> np.ndarray:
        """Gradients ``(k, 2)`` ``(dh/dx, dh/dy)`` at points ``xy`` ``(k, 2)``."""
        ...

    @property
    def lipschitz(self) -> float:
        """An upper bound of ``|grad h|`` over the plane (dimensionless)."""
        ...

    def to_spec(self) -> dict[str, Any]:
        """A JSON-able dict that :func:`terrain_from_spec` turns back into this terrain."""
        ...


def check_xy(xy: object) -> np.ndarray:
    """Convert points to a ``(k, 2)`` float array (a ``(k, 3)`` array is cut to x, y)."""
    arr = np.asarray(xy, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] in (2, 3):
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] not in (2, 3):
        raise InputError(f"terrain: expected points of shape (k, 2), got {arr.shape}")
    return arr[:, :2]


def _number(spec: dict[str, Any], key: str, default: float | None = None) -> float:
    value = spec.get(key, default)
    if value is None:
        raise InputError(f"terrain.{key}: missing")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"terrain.{key}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise InputError(f"terrain.{key}: must be finite, got {value!r}")
    return float(value)


def _vector2(spec: dict[str, Any], key: str, default: tuple[float, float]) -> tuple[float, float]:
    value = spec.get(key, default)
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    ):
        raise InputError(f"terrain.{key}: expected two finite numbers, got {value!r}")
    return float(value[0]), float(value[1])


@dataclass(frozen=True)
class FlatGround:
    """The plane ``z = z0`` (m)."""

    z0: float = 0.0

    def height(self, xy: np.ndarray) -> np.ndarray:
        return np.full(check_xy(xy).shape[0], self.z0)

    def gradient(self, xy: np.ndarray) -> np.ndarray:
        return np.zeros((check_xy(xy).shape[0], 2))

    @property
    def lipschitz(self) -> float:
        return 0.0

    def to_spec(self) -> dict[str, Any]:
        return {"type": "flat", "z0": self.z0}


@dataclass(frozen=True)
class Slope:
    """The plane ``z = z0 + gradient . (x, y)``; ``gradient`` dimensionless (rise over run)."""

    gradient_xy: tuple[float, float] = (0.0, 0.0)
    z0: float = 0.0

    @classmethod
    def from_angle(cls, angle: float, direction: tuple[float, float] = (1.0, 0.0), z0: float = 0.0) -> Slope:
        """A slope rising at ``angle`` (rad, in (-pi/2, pi/2)) along ``direction`` in the plane."""
        if not -math.pi / 2 < angle < math.pi / 2:
            raise InputError(f"terrain.angle: must be in (-pi/2, pi/2) rad, got {angle}")
        d = np.asarray(direction, dtype=float)
        norm = float(np.hypot(d[0], d[1]))
        if norm == 0:
            raise InputError("terrain.direction: must be a nonzero vector")
        g = math.tan(angle) * d / norm
        return cls((float(g[0]), float(g[1])), z0)

    def height(self, xy: np.ndarray) -> np.ndarray:
        p = check_xy(xy)
        return self.z0 + p @ np.asarray(self.gradient_xy)

    def gradient(self, xy: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.gradient_xy), (check_xy(xy).shape[0], 2)).copy()

    @property
    def lipschitz(self) -> float:
        return float(np.hypot(*self.gradient_xy))

    def to_spec(self) -> dict[str, Any]:
        return {"type": "slope", "gradient": list(self.gradient_xy), "z0": self.z0}


@dataclass(frozen=True)
class Step:
    """A step up by ``height`` (m) where ``u = (x, y) . direction`` passes ``position`` (m).

    The step is smoothed over ``u`` in ``[position - ramp/2, position + ramp/2]`` by the
    C1 smoothstep ``3 t^2 - 2 t^3``; elsewhere the ground is flat at ``z0`` (before) and
    ``z0 + height`` (after). ``direction`` is normalised; ``height`` may be negative (a
    step down).
    """

    height_m: float = 0.1
    position: float = 0.0
    direction: tuple[float, float] = (1.0, 0.0)
    ramp: float = 0.01
    z0: float = 0.0

    def __post_init__(self) -> None:
        for name in ("height_m", "position", "ramp", "z0"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"terrain.{name}: must be finite, got {getattr(self, name)}")
        if not self.ramp > 0:
            raise InputError(f"terrain.ramp: must be > 0 m (the width the step is smoothed over), got {self.ramp}")
        norm = math.hypot(*self.direction)
        if not (math.isfinite(norm) and norm > 0):
            raise InputError(f"terrain.direction: must be a nonzero vector, got {self.direction}")
        object.__setattr__(self, "direction", (self.direction[0] / norm, self.direction[1] / norm))

    def _t(self, xy: np.ndarray) -> np.ndarray:
        u = check_xy(xy) @ np.asarray(self.direction)
        return np.clip((u - self.position) / self.ramp + 0.5, 0.0, 1.0)

    def height(self, xy: np.ndarray) -> np.ndarray:
        t = self._t(xy)
        return self.z0 + self.height_m * t * t * (3.0 - 2.0 * t)

    def gradient(self, xy: np.ndarray) -> np.ndarray:
        t = self._t(xy)
        dh_du = self.height_m * 6.0 * t * (1.0 - t) / self.ramp  # zero outside the ramp (t clipped to 0 or 1)
        return dh_du[:, None] * np.asarray(self.direction)[None, :]

    @property
    def lipschitz(self) -> float:
        return 1.5 * abs(self.height_m) / self.ramp

    def to_spec(self) -> dict[str, Any]:
        return {
            "type": "step",
            "height": self.height_m,
            "position": self.position,
            "direction": list(self.direction),
            "ramp": self.ramp,
            "z0": self.z0,
        }


class Heightmap:
    """Heights on a square grid, interpolated bilinearly.

    Node ``(i, j)`` of ``heights`` ``(ny, nx)`` sits at ``x = origin[0] + j * resolution``,
    ``y = origin[1] + i * resolution`` and has height ``z_scale * heights[i, j]`` (m).
    Points beyond the grid take the height of the nearest border point (the gradient
    across the border is then zero). Inside a cell the height is the bilinear patch of
    its four nodes and the gradient is that patch's; on a cell boundary the cell with the
    larger index is used (the height is continuous, the gradient jumps).

    Parameters
    ----------
    heights : array_like (ny, nx), ny, nx >= 2
        Finite heights before scaling.
    resolution : float
        Node spacing (m), > 0.
    origin : (float, float)
        Position of node ``(0, 0)`` (m).
    z_scale : float
        Factor applied to ``heights`` (m per unit).
    """

    def __init__(
        self,
        heights: np.ndarray,
        resolution: float,
        origin: tuple[float, float] = (0.0, 0.0),
        z_scale: float = 1.0,
    ) -> None:
        h = np.asarray(heights, dtype=np.float64)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
            raise InputError(f"terrain.heights: expected a 2-D grid of at least 2 x 2, got shape {h.shape}")
        if not np.all(np.isfinite(h)):
            i, j = np.argwhere(~np.isfinite(h))[0]
            raise InputError(f"terrain.heights[{i}][{j}]: must be finite, got {h[i, j]}")
        for name, v in (("resolution", resolution), ("z_scale", z_scale), ("origin", origin[0]), ("origin", origin[1])):
            if not math.isfinite(v):
                raise InputError(f"terrain.{name}: must be finite, got {v}")
        if not resolution > 0:
            raise InputError(f"terrain.resolution: must be > 0 m, got {resolution}")
        self.heights = h
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        self.z_scale = float(z_scale)
        self._z = self.z_scale * h
        # |grad| on a bilinear patch is at most sqrt(max|dz/dx|^2 + max|dz/dy|^2) over its edges
        gx = np.abs(np.diff(self._z, axis=1)).max() / self.resolution
        gy = np.abs(np.diff(self._z, axis=0)).max() / self.resolution
        self._lipschitz = float(math.hypot(gx, gy))

    def _cell(self, xy: np.ndarray) -> tuple[np.ndarray, ...]:
        p = check_xy(xy)
        ny, nx = self._z.shape
        u = (p[:, 0] - self.origin[0]) / self.resolution
        v = (p[:, 1] - self.origin[1]) / self.resolution
        inside_x = (u >= 0) & (u <= nx - 1)
        inside_y = (v >= 0) & (v <= ny - 1)
        u = np.clip(u, 0.0, nx - 1.0)
        v = np.clip(v, 0.0, ny - 1.0)
        j = np.minimum(np.floor(u).astype(np.int64), nx - 2)
        i = np.minimum(np.floor(v).astype(np.int64), ny - 2)
        return u - j, v - i, i, j, inside_x, inside_y

    def height(self, xy: np.ndarray) -> np.ndarray:
        tx, ty, i, j, _, _ = self._cell(xy)
        z = self._z
        return (1 - ty) * ((1 - tx) * z[i, j] + tx * z[i, j + 1]) + ty * ((1 - tx) * z[i + 1, j] + tx * z[i + 1, j + 1])

    def gradient(self, xy: np.ndarray) -> np.ndarray:
        tx, ty, i, j, inx, iny = self._cell(xy)
        z = self._z
        r = self.resolution
        dx = ((1 - ty) * (z[i, j + 1] - z[i, j]) + ty * (z[i + 1, j + 1] - z[i + 1, j])) / r
        dy = ((1 - tx) * (z[i + 1, j] - z[i, j]) + tx * (z[i + 1, j + 1] - z[i, j + 1])) / r
        return np.stack([np.where(inx, dx, 0.0), np.where(iny, dy, 0.0)], axis=1)

    @property
    def lipschitz(self) -> float:
        return self._lipschitz

    def to_spec(self) -> dict[str, Any]:
        return {
            "type": "heightmap",
            "heights": self.heights.tolist(),
            "resolution": self.resolution,
            "origin": list(self.origin),
            "z_scale": self.z_scale,
        }

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Heightmap):
            return NotImplemented
        return np.array_equal(self.heights, other.heights) and (self.resolution, self.origin, self.z_scale) == (
            other.resolution,
            other.origin,
            other.z_scale,
        )

    __hash__ = None  # type: ignore[assignment]  # mutable array inside: not hashable

    def __repr__(self) -> str:
        ny, nx = self.heights.shape
        return f"Heightmap({ny}x{nx}, resolution={self.resolution:g}, origin={self.origin}, z_scale={self.z_scale:g})"


#: The fields of each terrain spec type (``"type"`` included).
_FIELDS: dict[str, frozenset[str]] = {
    "flat": frozenset({"type", "z0"}),
    "slope": frozenset({"type", "z0", "gradient", "angle", "direction"}),
    "step": frozenset({"type", "z0", "height", "position", "direction", "ramp"}),
    "heightmap": frozenset({"type", "heights", "resolution", "origin", "z_scale"}),
}


def terrain_from_spec(spec: object) -> Terrain:
    """Build a terrain from its spec (a dict, or its JSON string).

    Specs: ``{"type": "flat", "z0": 0}``; ``{"type": "slope", "gradient": [gx, gy],
    "z0": 0}`` or ``{"type": "slope", "angle": rad, "direction": [dx, dy]}``;
    ``{"type": "step", "height": 0.1, "position": 1.0, "direction": [1, 0],
    "ramp": 0.01, "z0": 0}``.

    Raises
    ------
    InputError
        The spec is not a dict, names an unknown type, holds a bad or unknown field, or a
        slope gives neither or both of ``gradient`` and ``angle``.
    """
    if isinstance(spec, str):
        import json

        try:
            spec = json.loads(spec)
        except json.JSONDecodeError as exc:
            raise InputError(f"terrain: not valid JSON ({exc})") from None
    if not isinstance(spec, dict):
        raise InputError(f"terrain: expected a dict with a 'type', got {type(spec).__name__}")
    kind = spec.get("type")
    fields = _FIELDS.get(kind) if isinstance(kind, str) else None
    if fields is not None:
        # A field this reader does not know would be dropped silently, and a scene's slope
        # ({"degrees": ...}) read as flat ground: the checker would certify against the wrong terrain.
        unknown = sorted(str(k) for k in spec if k not in fields)
        if unknown:
            raise InputError(
                f"terrain: unknown field(s) {', '.join(map(repr, unknown))} for type {kind!r}; "
                f"expected {', '.join(map(repr, sorted(fields)))}"
            )
    z0 = _number(spec, "z0", 0.0)
    if kind == "flat":
        return FlatGround(z0)
    if kind == "slope":
        if ("angle" in spec) == ("gradient" in spec):
            raise InputError("terrain: a slope needs either 'gradient' [gx, gy] or 'angle' (rad), not both or neither")
        if "direction" in spec and "angle" not in spec:
            raise InputError("terrain: a slope's 'direction' goes with 'angle', not with 'gradient'")
        if "angle" in spec:
            return Slope.from_angle(_number(spec, "angle"), _vector2(spec, "direction", (1.0, 0.0)), z0)
        return Slope(_vector2(spec, "gradient", (0.0, 0.0)), z0)
    if kind == "step":
        return Step(
            height_m=_number(spec, "height", 0.1),
            position=_number(spec, "position", 0.0),
            direction=_vector2(spec, "direction", (1.0, 0.0)),
            ramp=_number(spec, "ramp", 0.01),
            z0=z0,
        )
    if kind == "heightmap":
        heights = spec.get("heights")
        if not isinstance(heights, list):
            raise InputError("terrain.heights: expected a list of rows of numbers (or use a scene's 'file')")
        try:
            grid = np.array(heights, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError("terrain.heights: expected equal-length rows of numbers") from None
        return Heightmap(
            grid,
            _number(spec, "resolution"),
            _vector2(spec, "origin", (0.0, 0.0)),
            _number(spec, "z_scale", 1.0),
        )
    raise InputError(f"terrain.type: expected 'flat', 'slope', 'step' or 'heightmap', got {kind!r}")


# Where the robot meets the ground: here, below constraints and statics, so that neither has to
# import the locomotion package for it (locomotion.contacts re-exports both).
def height_above_ground(positions: np.ndarray, terrain: object | None = None) -> np.ndarray:
    """Height of each vertex above the terrain, ``z - h(x, y)``, shape ``(n,)``, metres.

    ``terrain`` is a :class:`larkit.terrain.Terrain` (``None``: the plane ``z = 0``).
    """
    positions = np.asarray(positions, dtype=np.float64)
    if terrain is None:
        return positions[:, 2].copy()
    return positions[:, 2] - terrain.height(positions[:, :2])  # type: ignore[attr-defined]


def contact_vertices(
    positions: np.ndarray, terrain: object | None = None, atol: float = TOL.contact_atol
) -> np.ndarray:
    """Indices (sorted, int64) of the vertices within ``atol`` (m) of the terrain.

    A vertex slightly below the ground (round-off of a roll) also counts as a contact.
    """
    return np.flatnonzero(height_above_ground(positions, terrain) <= atol).astype(np.int64)


def ground_normals(positions: np.ndarray, contacts: np.ndarray, terrain: Any) -> np.ndarray | None:
    """Unit terrain normals ``(c, 3)`` at the contacts, or None on flat ground."""
    if terrain is None or not len(contacts):
        return None
    grad = np.asarray(terrain.gradient(positions[contacts, :2]), dtype=np.float64).reshape(-1, 2)
    nrm = np.concatenate([-grad, np.ones((len(contacts), 1))], axis=1)
    return nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
