"""Waypoint paths for locomotion: the built-in ``s-curve`` and CSV / JSON waypoint files.

A path is a sequence of corner waypoints ``(x, y)`` (m) that the centre of mass visits in
order; the prescribed path is the polyline from the start (the initial centre of mass)
through them, against which tracking error is measured.

* Built-in paths are relative to the start: ``s-curve`` is the paper's "S" (Fig. 4), five
  corners of a 3 m x 3 m S drawn as straight segments (right 3 m, up 1.5 m, left 3 m,
  up 1.5 m, right 3 m): about one ``pyramid34`` (4 m base, 1 m members) wide, so that it
  takes several rolls per segment.
* Files hold absolute coordinates. CSV: one ``x,y`` per line, an optional header naming
  the columns ``x`` and ``y`` (other columns are then ignored), ``#`` comments and blank
  lines skipped. JSON: ``[[x, y], ...]``, ``[{"x": .., "y": ..}, ...]`` or
  ``{"waypoints": <either>}``. Errors name the file, line and column (CSV) or the index
  (JSON).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..tolerances import TOL

__all__ = [
    "BUILTIN_PATHS",
    "WaypointFileError",
    "WaypointPath",
    "distance_to_polyline",
    "load_waypoints",
    "resolve_path",
    "s_curve",
]


class WaypointFileError(InputError):
    """A waypoint file is unreadable or malformed; the message names file, line and column."""


def s_curve(width: float = 3.0, height: float = 3.0) -> np.ndarray:
    """The paper's "S" (Fig. 4) as corner waypoints ``(5, 2)`` relative to the start (m).

    From the start (0, 0): right ``width``, up ``height/2``, left ``width``, up
    ``height/2``, right ``width`` -- an S read from its top.
    """
    if not (width > 0 and height > 0 and math.isfinite(width) and math.isfinite(height)):
        raise InputError(f"s-curve: width and height must be positive, got {width}, {height}")
    h = height / 2.0
    return np.array([[width, 0.0], [width, h], [0.0, h], [0.0, 2 * h], [width, 2 * h]])


#: Built-in paths by name: functions returning waypoints relative to the start.
BUILTIN_PATHS: dict[str, Callable[[], np.ndarray]] = {"s-curve": s_curve}


@dataclass(frozen=True)
class WaypointPath:
    """Waypoints in world coordinates and where the path starts.

    Attributes
    ----------
    name : str
        The built-in name or the file path.
    waypoints : ndarray (w, 2)
        Corner waypoints (m), visited in order.
    start : ndarray (2,)
        The start of the prescribed polyline (the initial centre of mass, m).
    """

    name: str
    waypoints: np.ndarray
    start: np.ndarray

    @property
    def polyline(self) -> np.ndarray:
        """The prescribed path ``(w + 1, 2)``: the start, then the waypoints."""
        return np.vstack([self.start[None, :], self.waypoints])


def _check_value(value: float, where: str, raw: str) -> float:
    if not math.isfinite(value):
        raise WaypointFileError(f"{where}: {raw!r} is not a finite number")
    if abs(value) > TOL.max_coordinate:
        raise WaypointFileError(f"{where}: {raw!r} exceeds {TOL.max_coordinate:g} m")
    return value


def _parse_csv(text: str, name: str) -> np.ndarray:
    rows: list[tuple[float, float]] = []
    cols: tuple[int, int] | None = None
    width: int | None = None
    for lineno, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        fields = [f.strip() for f in body.split(",")]
        if cols is None and not rows:
            lowered = [f.lower() for f in fields]
            if "x" in lowered and "y" in lowered:
                cols, width = (lowered.index("x"), lowered.index("y")), len(fields)
                continue
        if cols is None:
            cols, width = (0, 1), 2
        if len(fields) != width:
            raise WaypointFileError(
                f"{name}: line {lineno}: expected {width} columns ({'x, y' if width == 2 else 'as the header'}), "
                f"got {len(fields)}"
            )
        xy = []
        for c in cols:
            where = f"{name}: line {lineno} column {c + 1}"
            try:
                value = float(fields[c])
            except ValueError:
                raise WaypointFileError(f"{where}: {fields[c]!r} is not a number") from None
            xy.append(_check_value(value, where, fields[c]))
        rows.append((xy[0], xy[1]))
    if not rows:
        raise WaypointFileError(f"{name}: no waypoints (expected lines of x,y)")
    return np.array(rows, dtype=np.float64)


def _json_number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise WaypointFileError(f"{where}: expected a number, got {json.dumps(value)[:40]}")
    return _check_value(float(value), where, str(value))


def _parse_json(text: str, name: str) -> np.ndarray:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise WaypointFileError(f"{name}: line {exc.lineno} column {exc.colno}: invalid JSON ({exc.msg})") from None
    key = "waypoints"
    if isinstance(data, dict):
        if "waypoints" not in data:
            raise WaypointFileError(f"{name}: expected a list of [x, y] or an object with 'waypoints'")
        data = data["waypoints"]
    if not isinstance(data, list) or not data:
        raise WaypointFileError(f"{name}: {key}: expected a non-empty list of [x, y]")
    rows = []
    for i, item in enumerate(data):
        where = f"{name}: {key}[{i}]"
        if isinstance(item, dict):
            missing = [c for c in ("x", "y") if c not in item]
            if missing:
                raise WaypointFileError(f"{where}: missing {missing[0]!r}")
            rows.append((_json_number(item["x"], f"{where}.x"), _json_number(item["y"], f"{where}.y")))
        elif isinstance(item, list):
            if len(item) != 2:
                raise WaypointFileError(f"{where}: expected [x, y], got {len(item)} values")
            rows.append((_json_number(item[0], f"{where}[0]"), _json_number(item[1], f"{where}[1]")))
        else:
            raise WaypointFileError(f"{where}: expected [x, y] or {{'x': .., 'y': ..}}, got {json.dumps(item)[:40]}")
    return np.array(rows, dtype=np.float64)


def load_waypoints(path: str | Path) -> np.ndarray:
    """Read waypoints ``(w, 2)`` (m) from a ``.csv`` (or ``.txt``) or ``.json`` file.

    Raises
    ------
    WaypointFileError
        The file cannot be read, has an unknown suffix, or holds a malformed,
        non-numeric, non-finite or missing value (the message names file, line, column).
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".csv", ".txt", ".json"):
        raise WaypointFileError(f"{p}: unknown waypoint file type {suffix or '(none)'!r}: use .csv or .json")
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise WaypointFileError(f"{p}: no such file") from None
    except UnicodeDecodeError as exc:
        raise WaypointFileError(f"{p}: not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise WaypointFileError(f"{p}: cannot read ({exc.strerror})") from None
    return _parse_json(text, str(p)) if suffix == ".json" else _parse_csv(text, str(p))


def resolve_path(spec: str, start_xy: np.ndarray) -> WaypointPath:
    """A built-in path name (placed relative to ``start_xy``) or a waypoint file (absolute).

    Raises
    ------
    WaypointFileError
        ``spec`` is neither a built-in name nor a readable waypoint file.
    """
    start = np.asarray(start_xy, dtype=np.float64)[:2].copy()
    if spec in BUILTIN_PATHS:
        return WaypointPath(spec, start + BUILTIN_PATHS[spec](), start)
    if not Path(spec).exists() and Path(spec).suffix == "":
        names = ", ".join(sorted(BUILTIN_PATHS))
        raise WaypointFileError(f"--path {spec!r}: neither a built-in path ({names}) nor a file")
    return WaypointPath(spec, load_waypoints(spec), start)


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (m) of each point ``(T, 2)`` to the polyline ``(k, 2)``, shape ``(T,)``."""
    p = np.asarray(points, dtype=np.float64)[:, None, :2]
    line = np.asarray(polyline, dtype=np.float64)
    if len(line) == 1:
        return np.hypot(*(p[:, 0] - line[0]).T)
    a, b = line[:-1][None], line[1:][None]
    ab = b - a
    ab2 = np.einsum("tij,tij->ti", ab, ab)
    t = np.clip(np.einsum("tij,tij->ti", p - a, ab) / np.where(ab2 > 0, ab2, 1.0), 0.0, 1.0)
    d = p - (a + t[..., None] * ab)
    return np.sqrt(np.einsum("tij,tij->ti", d, d).min(axis=1))
