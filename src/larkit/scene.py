"""Scenes for planning: terrain, obstacles, start and goal (``docs/scene-format.md``).

A scene file is JSON::

    {"terrain": {"type": "slope", "degrees": 5.7, "direction_deg": 0},
     "obstacles": [{"type": "box", "center": [2, 0, 0.5], "size": [0.2, 3, 1], "yaw_deg": 0},
                   {"type": "cylinder", "center": [3, 1], "radius": 0.3, "height": 1.0}],
     "start": [0, 0], "start_yaw_deg": 0, "goal": [5, 0], "goal_tolerance": 0.3}

:func:`load_scene` validates every field and raises :class:`SceneError` (an
``InputError``) naming the file and the field, e.g. ``scene.json: obstacles[1].radius:
must be > 0 m, got -1``. A heightmap's ``file`` (``.npy`` or ``.csv``) is read relative to
the scene file and embedded, so :meth:`Scene.to_spec` (what a trajectory records) is
self-contained. Built-in scenes: :func:`get_scene`, :func:`list_scenes`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .constraints.obstacles import Box, Cylinder, Obstacle
from .errors import InputError
from .terrain import FlatGround, Heightmap, Slope, Step, Terrain

__all__ = ["Scene", "SceneError", "get_scene", "list_scenes", "load_scene", "resolve_scene", "scene_from_spec"]

#: A cylinder standing on the terrain reaches this far (m) below the lowest terrain point
#: under it, so no joint can pass beneath it on uneven ground.
_CYLINDER_FOOT = 1.0


class SceneError(InputError):
    """A scene file or spec is malformed; the message names the file and the field."""


@dataclass(frozen=True)
class Scene:
    """A planning scene.

    Attributes
    ----------
    name : str
    terrain : Terrain
    obstacles : tuple of Box or Cylinder
    start : ndarray (2,)
        Where the robot's centre of mass is placed (m).
    start_yaw : float
        Rotation of the robot about the vertical before it is placed (rad).
    goal : ndarray (2,) or None
        Target of the centre of mass (m).
    goal_tolerance : float
        The goal is reached when the centre of mass is this close (m, horizontal).
    spec : dict
        The validated JSON spec (heightmap grid embedded).
    """

    name: str
    terrain: Terrain
    obstacles: tuple[Obstacle, ...]
    start: np.ndarray
    start_yaw: float
    goal: np.ndarray | None
    goal_tolerance: float
    spec: dict

    def to_spec(self) -> dict:
        return self.spec

    def with_goal(self, goal: tuple[float, float]) -> Scene:
        """The same scene with another goal (m)."""
        spec = dict(self.spec, goal=[float(goal[0]), float(goal[1])])
        return scene_from_spec(spec, self.name)


def _fail(where: str, field: str, what: str) -> SceneError:
    return SceneError(f"{where}: {field}: {what}")


def _num(d: dict, key: str, where: str, field: str, default: float | None = None, positive: bool = False) -> float:
    if key not in d and default is not None:
        return float(default)
    if key not in d:
        raise _fail(where, f"{field}.{key}" if field else key, "missing")
    v = d[key]
    name = f"{field}.{key}" if field else key
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _fail(where, name, f"expected a finite number, got {v!r}")
    if positive and not v > 0:
        raise _fail(where, name, f"must be > 0, got {v!r}")
    return float(v)


def _vec(d: dict, key: str, where: str, field: str, n: int, positive: bool = False) -> tuple[float, ...]:
    name = f"{field}.{key}" if field else key
    if key not in d:
        raise _fail(where, name, "missing")
    v = d[key]
    ok = isinstance(v, (list, tuple)) and len(v) == n
    ok = ok and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    if not ok:
        raise _fail(where, name, f"expected {n} finite numbers, got {v!r}")
    if positive and not all(x > 0 for x in v):
        raise _fail(where, name, f"every entry must be > 0, got {v!r}")
    return tuple(float(x) for x in v)


def _check_keys(d: dict, allowed: set[str], where: str, field: str) -> None:
    extra = sorted(set(d) - allowed)
    if extra:
        raise _fail(
            where, f"{field}.{extra[0]}" if field else extra[0], f"unknown key (allowed: {', '.join(sorted(allowed))})"
        )


def _read_grid(path: Path, where: str) -> np.ndarray:
    if not path.is_file():
        raise _fail(where, "terrain.file", f"no such file {str(path)!r}")
    try:
        if path.suffix == ".npy":
            grid = np.load(path, allow_pickle=False)
        elif path.suffix == ".csv":
            grid = np.loadtxt(path, delimiter=",", ndmin=2)
        else:
            raise _fail(where, "terrain.file", f"expected a .npy or .csv file, got {path.name!r}")
    except SceneError:
        raise
    except (OSError, ValueError) as exc:
        raise _fail(where, "terrain.file", f"cannot read {path.name!r} ({exc})") from None
    return np.asarray(grid, dtype=np.float64)


def _terrain(spec: Any, where: str, base: Path | None) -> tuple[Terrain, dict]:
    if not isinstance(spec, dict):
        raise _fail(where, "terrain", f"expected an object with a 'type', got {spec!r}")
    kind = spec.get("type")
    if kind == "flat":
        _check_keys(spec, {"type", "z0"}, where, "terrain")
        t: Terrain = FlatGround(_num(spec, "z0", where, "terrain", 0.0))
        return t, dict(spec)
    if kind == "slope":
        _check_keys(spec, {"type", "degrees", "direction_deg"}, where, "terrain")
        deg = _num(spec, "degrees", where, "terrain")
        if not -80 <= deg <= 80:
            raise _fail(where, "terrain.degrees", f"must be within [-80, 80], got {deg}")
        a = math.radians(_num(spec, "direction_deg", where, "terrain", 0.0))
        return Slope.from_angle(math.radians(deg), (math.cos(a), math.sin(a))), dict(spec)
    if kind == "step":
        _check_keys(spec, {"type", "height", "x", "ramp"}, where, "terrain")
        height = _num(spec, "height", where, "terrain")
        ramp = _num(spec, "ramp", where, "terrain", 0.05, positive=True)
        return Step(height, _num(spec, "x", where, "terrain"), ramp=ramp), dict(spec)
    if kind == "heightmap":
        _check_keys(spec, {"type", "file", "heights", "resolution", "origin", "z_scale"}, where, "terrain")
        if ("file" in spec) == ("heights" in spec):
            raise _fail(where, "terrain", "a heightmap needs exactly one of 'file' and 'heights'")
        if "file" in spec:
            if not isinstance(spec["file"], str):
                raise _fail(where, "terrain.file", f"expected a path string, got {spec['file']!r}")
            path = Path(spec["file"])
            grid = _read_grid(path if path.is_absolute() or base is None else base / path, where)
        else:
            try:
                grid = np.array(spec["heights"], dtype=np.float64)
            except (TypeError, ValueError):
                raise _fail(where, "terrain.heights", "expected equal-length rows of numbers") from None
        res = _num(spec, "resolution", where, "terrain", positive=True)
        origin = _vec(spec, "origin", where, "terrain", 2) if "origin" in spec else (0.0, 0.0)
        zs = _num(spec, "z_scale", where, "terrain", 1.0)
        try:
            hm = Heightmap(grid, res, (origin[0], origin[1]), zs)
        except InputError as exc:
            raise _fail(where, "terrain", str(exc).removeprefix("terrain.")) from None
        out = {"type": "heightmap", "heights": grid.tolist(), "resolution": res, "origin": list(origin), "z_scale": zs}
        return hm, out
    raise _fail(where, "terrain.type", f"expected 'flat', 'slope', 'step' or 'heightmap', got {kind!r}")


def _obstacle(spec: Any, where: str, field: str, terrain: Terrain) -> Obstacle:
    if not isinstance(spec, dict):
        raise _fail(where, field, f"expected an object with a 'type', got {spec!r}")
    kind = spec.get("type")
    if kind == "box":
        _check_keys(spec, {"type", "center", "size", "yaw_deg"}, where, field)
        c = _vec(spec, "center", where, field, 3)
        s = _vec(spec, "size", where, field, 3, positive=True)
        return Box((c[0], c[1], c[2]), (s[0], s[1], s[2]), math.radians(_num(spec, "yaw_deg", where, field, 0.0)))
    if kind == "cylinder":
        _check_keys(spec, {"type", "center", "radius", "height", "z_lo", "z_hi"}, where, field)
        c = _vec(spec, "center", where, field, 2)
        r = _num(spec, "radius", where, field, positive=True)
        if ("height" in spec) == ("z_lo" in spec or "z_hi" in spec):
            raise _fail(where, field, "a cylinder needs either 'height' or both 'z_lo' and 'z_hi'")
        if "height" not in spec:  # absolute bounds, the form Cylinder.to_spec writes
            lo, hi = _num(spec, "z_lo", where, field), _num(spec, "z_hi", where, field)
            if not hi > lo:
                raise _fail(where, f"{field}.z_hi", f"must be > z_lo ({lo!r}), got {hi!r}")
            return Cylinder((c[0], c[1]), r, lo, hi)
        h = _num(spec, "height", where, field, positive=True)
        ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        ring = np.array(c) + np.concatenate([[[0.0, 0.0]], r * np.stack([np.cos(ang), np.sin(ang)], axis=1)])
        base = float(terrain.height(ring[:1])[0])
        lowest = float(np.min(terrain.height(ring)))
        return Cylinder((c[0], c[1]), r, lowest - _CYLINDER_FOOT, base + h)
    raise _fail(where, f"{field}.type", f"expected 'box' or 'cylinder', got {kind!r}")


def scene_from_spec(spec: object, where: str = "scene", base: Path | None = None) -> Scene:
    """Build a scene from its spec (a dict or its JSON string); ``where`` prefixes errors.

    Raises
    ------
    SceneError
        Any malformed field, named.
    """
    if isinstance(spec, str):
        try:
            spec = json.loads(spec)
        except json.JSONDecodeError as exc:
            raise SceneError(f"{where}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") from None
    if not isinstance(spec, dict):
        raise SceneError(f"{where}: expected a JSON object, got {type(spec).__name__}")
    _check_keys(spec, {"name", "terrain", "obstacles", "start", "start_yaw_deg", "goal", "goal_tolerance"}, where, "")
    terrain, tspec = _terrain(spec.get("terrain", {"type": "flat"}), where, base)
    obs_spec = spec.get("obstacles", [])
    if not isinstance(obs_spec, list):
        raise _fail(where, "obstacles", f"expected a list, got {obs_spec!r}")
    obstacles = tuple(_obstacle(o, where, f"obstacles[{i}]", terrain) for i, o in enumerate(obs_spec))
    start = np.array(_vec(spec, "start", where, "", 2)) if "start" in spec else np.zeros(2)
    goal = np.array(_vec(spec, "goal", where, "", 2)) if spec.get("goal") is not None else None
    tol = _num(spec, "goal_tolerance", where, "", 0.3, positive=True)
    yaw = math.radians(_num(spec, "start_yaw_deg", where, "", 0.0))
    name = spec.get("name", where)
    if not isinstance(name, str):
        raise _fail(where, "name", f"expected a string, got {name!r}")
    out = dict(spec, terrain=tspec, obstacles=obs_spec, start=start.tolist(), goal_tolerance=tol, name=name)
    if goal is not None:
        out["goal"] = goal.tolist()
    return Scene(name, terrain, obstacles, start, yaw, goal, tol, out)


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file (JSON). Raises SceneError naming the file and field."""
    p = Path(path)
    if not p.is_file():
        raise SceneError(f"{p}: no such scene file")
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{p}: cannot read ({exc})") from None
    return scene_from_spec(text, str(p), p.parent)


# --- built-in scenes -----------------------------------------------------------------


def _wall(x: float, y0: float, y1: float, thick: float = 0.2, height: float = 1.2) -> dict:
    return {"type": "box", "center": [x, 0.5 * (y0 + y1), 0.5 * height - 0.5], "size": [thick, y1 - y0, height + 1.0]}


def _valley() -> dict:
    xs = np.arange(-2.0, 8.01, 0.5)
    ys = np.arange(-4.0, 4.01, 0.5)
    X, Y = np.meshgrid(xs, ys)
    del X
    z = 0.06 * np.abs(Y)  # a V across y, the floor along x: 6 % side slopes
    return {"type": "heightmap", "heights": np.round(z, 6).tolist(), "resolution": 0.5, "origin": [-2.0, -4.0]}


def _bumps(seed: int = 7) -> dict:
    rng = np.random.default_rng(seed)
    coarse = rng.uniform(0.0, 1.0, (6, 8))
    # upsample smoothly (bilinear on a 4x finer grid) so slopes stay gentle
    from .terrain import Heightmap as _H

    hm = _H(coarse, 1.5, (-2.0, -4.0), 0.08)
    xs = np.arange(-2.0, 8.51, 0.5)
    ys = np.arange(-4.0, 3.51, 0.5)
    X, Y = np.meshgrid(xs, ys)
    z = hm.height(np.stack([X.ravel(), Y.ravel()], axis=1)).reshape(X.shape)
    return {"type": "heightmap", "heights": np.round(z, 6).tolist(), "resolution": 0.5, "origin": [-2.0, -4.0]}


def _builtin_specs() -> dict[str, tuple[str, Callable[[], dict]]]:
    start, goal = [0.5, 0.3], [5.5, 0.3]
    base = {"start": start, "goal": goal, "goal_tolerance": 0.4}
    return {
        "flat": ("flat ground, no obstacles", lambda: dict(base, terrain={"type": "flat"})),
        "slope-10": (
            "a 10 % slope rising toward the goal",
            lambda: dict(base, terrain={"type": "slope", "degrees": 5.71, "direction_deg": 0}),
        ),
        "slope-20": (
            "a 20 % slope rising toward the goal",
            lambda: dict(base, terrain={"type": "slope", "degrees": 11.31, "direction_deg": 0}),
        ),
        "step": (
            "a 10 cm step across the path",
            lambda: dict(base, terrain={"type": "step", "height": 0.1, "x": 3.0, "ramp": 0.2}),
        ),
        "valley": ("along the floor of a V valley (heightmap)", lambda: dict(base, terrain=_valley())),
        "bumps": ("a random smooth height field (heightmap, 8 cm)", lambda: dict(base, terrain=_bumps())),
        "wall-detour": (
            "a wall across the straight line, open on the +y side only",
            lambda: dict(base, terrain={"type": "flat"}, obstacles=[_wall(3.0, -6.0, 1.6)]),
        ),
        "wall-gap": (
            "a wall with a 2.4 m gap beside the straight line",
            lambda: dict(base, terrain={"type": "flat"}, obstacles=[_wall(3.0, -6.0, 0.4), _wall(3.0, 2.8, 6.0)]),
        ),
        "narrow-passage": (
            "a 2.6 m wide corridor between two long boxes",
            lambda: dict(
                base,
                terrain={"type": "flat"},
                obstacles=[_wall(3.0, -6.0, -1.0, thick=2.0), _wall(3.0, 1.6, 6.0, thick=2.0)],
            ),
        ),
        "thin-wall": (
            "a thin wall, 5 cm thick, across the path with open ends",
            lambda: dict(base, terrain={"type": "flat"}, obstacles=[_wall(3.0, -2.0, 2.0, thick=0.05)]),
        ),
        "cylinders": (
            "a field of cylinders on a 10 % slope",
            lambda: dict(
                base,
                terrain={"type": "slope", "degrees": 5.71, "direction_deg": 0},
                obstacles=[
                    {"type": "cylinder", "center": [2.5, 0.4], "radius": 0.35, "height": 1.0},
                    {"type": "cylinder", "center": [3.5, -1.6], "radius": 0.35, "height": 1.0},
                    {"type": "cylinder", "center": [4.0, 2.0], "radius": 0.35, "height": 1.0},
                ],
            ),
        ),
        "closed-box": (
            "the goal inside a closed box of walls: unreachable",
            lambda: dict(
                base,
                terrain={"type": "flat"},
                obstacles=[_wall(4.0, -1.5, 2.0), _wall(7.0, -1.5, 2.0)]
                + [{"type": "box", "center": [5.5, y, 0.1], "size": [3.2, 0.2, 2.2]} for y in (-1.5, 2.0)],
            ),
        ),
    }


def list_scenes() -> list[tuple[str, str]]:
    """``(name, description)`` of every built-in scene."""
    return [(name, desc) for name, (desc, _) in _builtin_specs().items()]


def get_scene(name: str) -> Scene:
    """A built-in scene by name. Raises SceneError for an unknown name."""
    specs = _builtin_specs()
    if name not in specs:
        raise SceneError(f"scene {name!r}: no such built-in scene (see `larkit scenes`: {', '.join(specs)})")
    return scene_from_spec(dict(specs[name][1](), name=name), name)


def resolve_scene(name_or_path: str) -> Scene:
    """A built-in scene name or a scene JSON file."""
    if name_or_path in _builtin_specs():
        return get_scene(name_or_path)
    if name_or_path.endswith(".json") or Path(name_or_path).exists():
        return load_scene(name_or_path)
    raise SceneError(f"scene {name_or_path!r}: neither a built-in scene (see `larkit scenes`) nor a file")
