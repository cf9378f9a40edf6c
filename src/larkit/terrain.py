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
  largest slope is ``1.5 |height| / ramp``.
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
    "Slope",
    "Step",
    "Terrain",
    "check_xy",
    "contact_vertices",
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


def terrain_from_spec(spec: object) -> Terrain:
    """Build a terrain from its spec (a dict, or its JSON string).

    Specs: ``{"type": "flat", "z0": 0}``; ``{"type": "slope", "gradient": [gx, gy],
    "z0": 0}`` or ``{"type": "slope", "angle": rad, "direction": [dx, dy]}``;
    ``{"type": "step", "height": 0.1, "position": 1.0, "direction": [1, 0],
    "ramp": 0.01, "z0": 0}``.

    Raises
    ------
    InputError
        The spec is not a dict, names an unknown type, or holds a bad field.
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
    z0 = _number(spec, "z0", 0.0)
    if kind == "flat":
        return FlatGround(z0)
    if kind == "slope":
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
    raise InputError(f"terrain.type: expected 'flat', 'slope' or 'step', got {kind!r}")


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
