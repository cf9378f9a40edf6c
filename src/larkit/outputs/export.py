"""Actuator commands for hardware: each actuator's length and rate at every time step.

``export_commands(traj, "commands.csv")`` (or ``.json``) writes, for every actuator in
the edge order of the robot file, its length ``L_k`` (m) and rate ``Ldot_k`` (m/s) at
every frame with the time column, and checks every length against
``[min_length, max_length]`` (eq. 1) and every rate against ``rate_limit``. The file is
written even when a check fails, so the faulty frames can be inspected; the returned
:class:`CommandTable` lists the violations. Formats: ``docs/outputs.md``.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..tolerances import TOL
from .view import view

__all__ = [
    "COMMAND_SUFFIXES",
    "CommandTable",
    "Violation",
    "actuator_commands",
    "describe_violations",
    "export_commands",
    "write_commands",
]

COMMAND_SUFFIXES = (".csv", ".json")
#: Significant digits written: 1e-10 relative, far below any actuator's resolution.
_DIGITS = 10


@dataclass(frozen=True)
class Violation:
    """One actuator out of its limits at one frame.

    Attributes
    ----------
    kind : {"min_length", "max_length", "rate"}
    actuator : int
        Index in the robot file's edge order.
    frame : int
    time : float
        Time of the frame (s).
    value : float
        The length (m) or rate (m/s) found.
    limit : float
        The bound it crosses (m, or m/s for ``rate``: ``rate_limit``, compared with ``|value|``).
    """

    kind: str
    actuator: int
    frame: int
    time: float
    value: float
    limit: float


@dataclass(frozen=True)
class CommandTable:
    """Per-frame actuator commands and the result of checking them.

    Attributes
    ----------
    time : ndarray, shape (T,)
        Seconds.
    lengths : ndarray, shape (T, m)
        ``lengths[k, j]`` is actuator ``j``'s length at ``time[k]`` (m).
    length_rates : ndarray, shape (T, m)
        ``length_rates[k, j]`` is the rate (m/s) commanded from ``time[k]`` to
        ``time[k+1]``; the last row is zero.
    edges : ndarray, shape (m, 2)
        Actuator ``j`` joins vertices ``edges[j]`` (robot-file order).
    min_length, max_length : float
        Length limits (m).
    rate_limit : float or None
        Rate limit (m/s), ``None`` when unlimited (rates are then not checked).
    violations : tuple of Violation
        Every (actuator, frame) out of its limits, by frame then actuator.
    robot_name, task : str or None
    """

    time: np.ndarray
    lengths: np.ndarray
    length_rates: np.ndarray
    edges: np.ndarray
    min_length: float
    max_length: float
    rate_limit: float | None
    violations: tuple[Violation, ...]
    robot_name: str | None = None
    task: str | None = None

    @property
    def ok(self) -> bool:
        """Every length and rate is within its limit."""
        return not self.violations

    @property
    def n_frames(self) -> int:
        return int(self.time.shape[0])

    @property
    def n_actuators(self) -> int:
        return int(self.edges.shape[0])


def actuator_commands(traj: Any) -> CommandTable:
    """The commands of ``traj`` with every violation of the actuator limits found.

    Lengths are the recorded ``lengths`` (else computed from ``positions``), rates the
    recorded ``length_rates`` (else the forward difference of the lengths). A length
    counts as within its limits when ``min_length - atol <= L <= max_length + atol`` and
    a rate when ``|L_dot| <= rate_limit + atol``, with ``atol = TOL.feasibility_atol``
    (1 micrometre, resp. 1 micrometre per second: the same slack as ``larkit check``).

    Parameters
    ----------
    traj : Trajectory or mapping
        Any object with the keys of the trajectory format.

    Returns
    -------
    CommandTable
    """
    tv = view(traj)
    atol = TOL.feasibility_atol
    L, Ld = tv.lengths, tv.length_rates
    checks: list[tuple[str, np.ndarray, np.ndarray, float]] = [
        ("min_length", L < tv.min_length - atol, L, tv.min_length),
        ("max_length", L > tv.max_length + atol, L, tv.max_length),
    ]
    if tv.rate_limit is not None:
        checks.append(("rate", np.abs(Ld) > tv.rate_limit + atol, Ld, tv.rate_limit))
    found: list[Violation] = []
    for kind, mask, values, limit in checks:
        for k, j in np.argwhere(mask):
            found.append(Violation(kind, int(j), int(k), float(tv.time[k]), float(values[k, j]), float(limit)))
    found.sort(key=lambda v: (v.frame, v.actuator, v.kind))
    return CommandTable(
        time=tv.time,
        lengths=L,
        length_rates=Ld,
        edges=tv.edges,
        min_length=tv.min_length,
        max_length=tv.max_length,
        rate_limit=tv.rate_limit,
        violations=tuple(found),
        robot_name=tv.robot_name,
        task=tv.task,
    )


def _check_command_path(out: str | os.PathLike[str]) -> Path:
    path = Path(out)
    if path.suffix.lower() not in COMMAND_SUFFIXES:
        raise InputError(f"{path}: unknown command file suffix '{path.suffix}'; use .csv or .json")
    return path


def _atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _csv_text(table: CommandTable) -> str:
    m = table.n_actuators
    header = ["time", *(f"L_{j}" for j in range(m)), *(f"Ldot_{j}" for j in range(m))]
    data = np.column_stack([table.time, table.lengths, table.length_rates])
    fmt = f"%.{_DIGITS}g"
    rows = [",".join(fmt % v for v in row) for row in data]
    return "\n".join([",".join(header), *rows]) + "\n"


def _json_array(a: np.ndarray) -> str:
    fmt = f"%.{_DIGITS}g"  # finite values only (checked by view), so valid JSON numbers
    if a.ndim == 1:
        return "[" + ",".join(fmt % v for v in a) + "]"
    return "[\n  " + ",\n  ".join(_json_array(row) for row in a) + "\n ]"


def _json_text(table: CommandTable, max_violations: int = 10_000) -> str:
    head = {
        "format": "larkit-actuator-commands",
        "version": 1,
        "robot_name": table.robot_name,
        "task": table.task,
        "n_actuators": table.n_actuators,
        "n_frames": table.n_frames,
        "units": {"time": "s", "lengths": "m", "length_rates": "m/s"},
        "rate_convention": "length_rates[k] is commanded from time[k] to time[k+1]; the last row is zero",
        "edges": table.edges.tolist(),
        "limits": {"min_length": table.min_length, "max_length": table.max_length, "rate_limit": table.rate_limit},
        "ok": table.ok,
        "n_violations": len(table.violations),
        "violations": [v.__dict__ for v in table.violations[:max_violations]],
    }
    # One key per line, one violation per line, one time step per line: readable and diffable.
    lines = [f" {json.dumps(k)}: {json.dumps(v)}" for k, v in head.items() if k != "violations"]
    shown = [json.dumps(v) for v in head["violations"]]
    lines.append(' "violations": [' + ("\n  " + ",\n  ".join(shown) + "\n ]" if shown else "]"))
    lines += [
        f' "{key}": {_json_array(a)}'
        for key, a in (("time", table.time), ("lengths", table.lengths), ("length_rates", table.length_rates))
    ]
    return "{\n" + ",\n".join(lines) + "\n}\n"


def write_commands(table: CommandTable, out: str | os.PathLike[str]) -> Path:
    """Write ``table`` as CSV or JSON (from the suffix of ``out``), atomically; returns the path."""
    path = _check_command_path(out)
    _atomic_write(path, _csv_text(table) if path.suffix.lower() == ".csv" else _json_text(table))
    return path


def export_commands(traj: Any, out: str | os.PathLike[str]) -> CommandTable:
    """Check the commands of ``traj`` and write them to ``out`` (``.csv`` or ``.json``).

    The file is written whether or not the check passes. Raises
    :class:`~larkit.errors.InputError` for an unknown suffix or a malformed trajectory.
    """
    _check_command_path(out)
    table = actuator_commands(traj)
    write_commands(table, out)
    return table


def _ranges(frames: np.ndarray) -> str:
    """``[1, 2, 3, 7, 9, 10]`` -> ``"1-3, 7, 9-10"``."""
    frames = np.unique(frames)
    breaks = np.flatnonzero(np.diff(frames) > 1)
    starts = np.concatenate([[frames[0]], frames[breaks + 1]])
    ends = np.concatenate([frames[breaks], [frames[-1]]])
    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in zip(starts, ends, strict=True))


def describe_violations(table: CommandTable, max_lines: int = 20) -> str:
    """Human-readable summary: one line per (actuator, kind) with its frames and worst value."""
    if table.ok:
        return "every length and rate is within its limits"
    groups: dict[tuple[int, str], list[Violation]] = {}
    for v in table.violations:
        groups.setdefault((v.actuator, v.kind), []).append(v)
    what = {
        "min_length": "shorter than min_length",
        "max_length": "longer than max_length",
        "rate": "|rate| above rate_limit",
    }
    unit = {"min_length": "m", "max_length": "m", "rate": "m/s"}
    lines = [
        f"{len(table.violations)} violations in {len({v.frame for v in table.violations})} frames, "
        f"{len({v.actuator for v in table.violations})} actuators:"
    ]
    for (j, kind), vs in sorted(groups.items()):
        worst = max(vs, key=lambda v: abs(v.value - v.limit) if kind != "rate" else abs(v.value))
        a, b = table.edges[j]
        lines.append(
            f"  actuator {j} ({a}-{b}) {what[kind]} ({worst.limit:g} {unit[kind]}) at frames "
            f"{_ranges(np.array([v.frame for v in vs]))}; worst {worst.value:.6g} {unit[kind]} "
            f"at frame {worst.frame} (t = {worst.time:g} s)"
        )
        if len(lines) > max_lines:
            lines.append(f"  ... and {len(groups) - max_lines} more actuator/limit pairs")
            break
    return "\n".join(lines)
