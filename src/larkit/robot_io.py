"""Robot files: the JSON format of ``docs/robot-format.md``, read with checks that name
the file, the field and the index of whatever is wrong."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InfeasibleStartError, InputError, RobotFileError
from .model import ActuatorLimits, Robot

__all__ = ["check_length_limits", "load_robot", "resolve_robot", "robot_from_dict", "robot_to_dict", "save_robot"]

_REQUIRED = ("vertices", "edges", "actuator")
_KNOWN = {"name", "vertices", "edges", "actuator", "masses", "description", "units"}
_ACTUATOR_REQUIRED = ("min_length", "max_length", "diameter")
_ACTUATOR_FORCE = ("mass", "stiffness", "max_compression", "max_tension")
_ACTUATOR_KNOWN = {*_ACTUATOR_REQUIRED, "rate_limit", "min_angle", *_ACTUATOR_FORCE}


def _number(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{field}: expected a number, got {json.dumps(value)}")
    if not math.isfinite(value):
        raise InputError(f"{field}: must be finite, got {value}")
    return float(value)


def _nested_numbers(value: Any, field: str, width: int) -> list[list[Any]]:
    """Check a JSON list of lists of ``width`` numbers before numpy sees it, to name the index."""
    if not isinstance(value, list):
        raise InputError(f"{field}: expected a list, got {type(value).__name__}")
    for i, row in enumerate(value):
        if not isinstance(row, list) or len(row) != width:
            raise InputError(f"{field}[{i}]: expected a list of {width} numbers, got {json.dumps(row)}")
        for k, v in enumerate(row):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise InputError(f"{field}[{i}][{k}]: expected a number, got {json.dumps(v)}")
    return value


def robot_from_dict(data: Any, default_name: str = "robot") -> Robot:
    """Build a :class:`Robot` from the parsed JSON object; raises :class:`InputError`."""
    if not isinstance(data, dict):
        raise InputError(f"expected a JSON object at the top level, got {type(data).__name__}")
    for key in _REQUIRED:
        if key not in data:
            raise InputError(f"missing field {key!r}")
    unknown = sorted(set(data) - _KNOWN)
    if unknown:
        raise InputError(f"unknown field {unknown[0]!r} (known: {', '.join(sorted(_KNOWN))})")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise InputError(f"name: expected a non-empty string, got {json.dumps(name)}")
    vertices = _nested_numbers(data["vertices"], "vertices", 3)
    edges = _nested_numbers(data["edges"], "edges", 2)
    for i, (a, b) in enumerate(edges):
        for k, v in enumerate((a, b)):
            if not isinstance(v, int):
                raise InputError(f"edges[{i}][{k}]: vertex index must be an integer, got {json.dumps(v)}")
    act = data["actuator"]
    if not isinstance(act, dict):
        raise InputError(f"actuator: expected an object, got {type(act).__name__}")
    for key in _ACTUATOR_REQUIRED:
        if key not in act:
            raise InputError(f"actuator: missing field {key!r}")
    unknown = sorted(set(act) - _ACTUATOR_KNOWN)
    if unknown:
        raise InputError(f"actuator: unknown field {unknown[0]!r} (known: {', '.join(sorted(_ACTUATOR_KNOWN))})")
    values = {k: _number(act[k], f"actuator.{k}") for k in act if act[k] is not None}
    limits = ActuatorLimits(
        min_length=values["min_length"],
        max_length=values["max_length"],
        diameter=values["diameter"],
        rate_limit=values.get("rate_limit"),
        min_angle=values.get("min_angle", 0.0),
        mass=values.get("mass", 0.0),
        stiffness=values.get("stiffness"),
        max_compression=values.get("max_compression"),
        max_tension=values.get("max_tension"),
    )
    masses = data.get("masses")
    if masses is not None:
        if not isinstance(masses, list):
            raise InputError(f"masses: expected a list of numbers, got {type(masses).__name__}")
        masses = [_number(v, f"masses[{i}]") for i, v in enumerate(masses)]
    positions = np.array(vertices, dtype=np.float64).reshape(-1, 3)
    edge_arr = np.array(edges, dtype=np.int64).reshape(-1, 2)
    return Robot(name, positions, edge_arr, limits, None if masses is None else np.asarray(masses))  # type: ignore[arg-type]


def load_robot(path: str | Path) -> Robot:
    """Read a robot file; any problem raises :class:`RobotFileError` naming the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RobotFileError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotFileError(f"{path}: cannot read ({exc})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise RobotFileError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    try:
        return robot_from_dict(data, default_name=path.stem)
    except InputError as exc:
        raise RobotFileError(f"{path}: {exc}") from None


def robot_to_dict(robot: Robot) -> dict[str, Any]:
    lim = robot.limits
    actuator: dict[str, Any] = {"min_length": lim.min_length, "max_length": lim.max_length, "diameter": lim.diameter}
    if lim.rate_limit is not None:
        actuator["rate_limit"] = lim.rate_limit
    if lim.min_angle:
        actuator["min_angle"] = lim.min_angle
    if lim.mass:
        actuator["mass"] = lim.mass
    for key in ("stiffness", "max_compression", "max_tension"):
        if getattr(lim, key) is not None:
            actuator[key] = getattr(lim, key)
    out: dict[str, Any] = {
        "name": robot.name,
        "vertices": robot.positions.tolist(),
        "edges": robot.edges.tolist(),
        "actuator": actuator,
    }
    if not np.all(robot.masses == robot.masses[0]):
        out["masses"] = robot.masses.tolist()
    return out


def save_robot(robot: Robot, path: str | Path) -> Path:
    """Write a robot file that :func:`load_robot` reads back exactly (JSON floats round-trip)."""
    path = Path(path)
    path.write_text(json.dumps(robot_to_dict(robot), indent=1) + "\n", encoding="utf-8")
    return path


def resolve_robot(name_or_path: str) -> Robot:
    """A built-in robot by name, or a robot file by path (a path is anything that exists
    or ends in ``.json``)."""
    from .robots import get_robot

    p = Path(name_or_path)
    if p.suffix.lower() == ".json" or p.exists():
        return load_robot(p)
    return get_robot(name_or_path)


def check_length_limits(robot: Robot, positions: np.ndarray | None = None, atol: float = 0.0) -> None:
    """Raise :class:`InfeasibleStartError` listing the actuators whose length is out of limits."""
    from .kinematics import lengths

    pos = robot.positions if positions is None else positions
    L = lengths(pos, robot.edges)
    lo, hi = robot.limits.min_length, robot.limits.max_length
    bad = np.flatnonzero((L < lo - atol) | (L > hi + atol))
    if bad.size:
        shown = ", ".join(f"{k} ({robot.edges[k, 0]}-{robot.edges[k, 1]}: {L[k]:.4g} m)" for k in bad[:5]) + (
            f" and {bad.size - 5} more" if bad.size > 5 else ""
        )
        raise InfeasibleStartError(
            f"robot {robot.name!r}: {bad.size} actuator(s) outside [{lo:g}, {hi:g}] m at the start: {shown}"
        )
