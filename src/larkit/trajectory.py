"""Trajectory records: the ``.npz`` format and a writer that saves as it goes.

The format is documented key by key in ``docs/trajectory-format.md``. A trajectory is
``T`` frames of a robot's vertex positions with the robot's graph and limits, and
optional per-frame records (centre of mass, lengths, commanded rates, contacts, rolls,
anything a task adds) and static data (terrain, target shape, waypoints).

:class:`TrajectoryWriter` keeps the frames in memory and atomically rewrites the file
(write a temporary file in the same directory, fsync, rename) at most every
``flush_every_s`` seconds and on :meth:`~TrajectoryWriter.close`, so the file on disk is
always a complete, readable trajectory of the frames appended up to its last flush. It
is marked ``complete = False`` until closed.
"""

from __future__ import annotations

import json
import math
import os
import time as _time
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .model import ActuatorLimits, Robot
from .runio import atomic_open
from .terrain import Terrain, terrain_from_spec

__all__ = [
    "FORMAT_VERSION",
    "Trajectory",
    "TrajectoryError",
    "TrajectoryWriter",
    "load_trajectory",
    "save_trajectory",
]

FORMAT_VERSION = 1

_REQUIRED = ("positions", "edges", "time", "min_length", "max_length", "diameter")
#: Statics parameters (docs/statics.md), recorded only when the robot or the task has them.
_FORCE_SCALARS = ("actuator_mass", "stiffness", "max_compression", "max_tension", "mu")
_SCALARS = ("min_length", "max_length", "diameter", "rate_limit", "min_angle", *_FORCE_SCALARS)
_STRINGS = ("robot_name", "task", "terrain")
_META = ("complete", "format_version")


class TrajectoryError(InputError):
    """A trajectory file or record is malformed; the message names the file and key."""


@dataclass
class Trajectory:
    """A recorded motion; fields are named as the ``.npz`` keys (see docs/trajectory-format.md).

    Attributes
    ----------
    positions : ndarray (T, n, 3), metres
    edges : ndarray (m, 2) int64
    time : ndarray (T,), seconds, non-decreasing
    min_length, max_length, diameter : float, metres
    com : ndarray (T, 3) or None
    lengths : ndarray (T, m) or None
    length_rates : ndarray (T, m) or None, m/s
        Row ``k`` is the command applied from ``time[k]`` to ``time[k+1]``; the last row
        is zero.
    contacts : ndarray (T, n) bool or None
    rolled : ndarray (T,) bool or None
        Frame ``k`` was reached by a roll (section IV) rather than by a commanded step.
    rate_limit, min_angle : float or None
    actuator_mass, stiffness, max_compression, max_tension : float or None
        Statics parameters of the robot (kg, N/m, N, N); absent when it has none.
    mu : float or None
        Friction coefficient of the task (statics), when it was given.
    masses : ndarray (n,) or None, kg
    robot_name, task : str or None
    terrain : str or None
        JSON spec of the terrain (``larkit.terrain.terrain_from_spec``).
    target_points : ndarray (k, 3) or None; faces : ndarray (f, 3) int or None;
    waypoints : ndarray (w, 2) or None
    complete : bool
        False while a run is still writing (or was interrupted).
    extra : dict of str to ndarray
        Any other key; per-frame ones have first dimension ``T``.
    """

    positions: np.ndarray
    edges: np.ndarray
    time: np.ndarray
    min_length: float
    max_length: float
    diameter: float
    com: np.ndarray | None = None
    lengths: np.ndarray | None = None
    length_rates: np.ndarray | None = None
    contacts: np.ndarray | None = None
    rolled: np.ndarray | None = None
    rate_limit: float | None = None
    min_angle: float | None = None
    actuator_mass: float | None = None
    stiffness: float | None = None
    max_compression: float | None = None
    max_tension: float | None = None
    mu: float | None = None
    masses: np.ndarray | None = None
    robot_name: str | None = None
    task: str | None = None
    terrain: str | None = None
    target_points: np.ndarray | None = None
    faces: np.ndarray | None = None
    waypoints: np.ndarray | None = None
    complete: bool = True
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_vertices(self) -> int:
        return int(self.positions.shape[1])

    @property
    def n_edges(self) -> int:
        return int(self.edges.shape[0])

    def limits(self) -> ActuatorLimits:
        """The actuator limits recorded in the trajectory."""
        return ActuatorLimits(
            self.min_length,
            self.max_length,
            self.diameter,
            self.rate_limit,
            self.min_angle or 0.0,
            mass=self.actuator_mass or 0.0,
            stiffness=self.stiffness,
            max_compression=self.max_compression,
            max_tension=self.max_tension,
        )

    def robot(self, frame: int = 0) -> Robot:
        """The robot, in the configuration of ``frame``."""
        return Robot(self.robot_name or "trajectory", self.positions[frame], self.edges, self.limits(), self.masses)  # type: ignore[arg-type]

    def terrain_model(self) -> Terrain | None:
        """The recorded terrain, or None (the flat plane z = 0)."""
        return None if self.terrain is None else terrain_from_spec(self.terrain)

    def validate(self, where: str = "trajectory") -> Trajectory:
        """Check shapes, dtypes and values; convert in place. Raises TrajectoryError."""
        _validate(self, where)
        return self


def _err(where: str, key: str, what: str) -> TrajectoryError:
    return TrajectoryError(f"{where}: key '{key}': {what}")


def _float_array(where: str, key: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise _err(where, key, "expected numbers") from None
    _check_shape(where, key, arr, shape)
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        raise _err(where, key, f"non-finite value at index {tuple(int(i) for i in bad[0])}")
    return arr


def _check_shape(where: str, key: str, arr: np.ndarray, shape: tuple[int | None, ...]) -> None:
    want = "(" + ", ".join("?" if s is None else str(s) for s in shape) + ")"
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)):
        raise _err(where, key, f"expected shape {want}, got {arr.shape}")


def _validate(tr: Trajectory, where: str) -> None:
    tr.positions = _float_array(where, "positions", tr.positions, (None, None, 3))
    T, n = tr.positions.shape[:2]
    if T < 1:
        raise _err(where, "positions", "a trajectory needs at least one frame")
    edges = np.asarray(tr.edges)
    if edges.dtype.kind not in "iu":
        raise _err(where, "edges", f"expected integer vertex indices, got dtype {edges.dtype}")
    _check_shape(where, "edges", edges, (None, 2))
    if edges.size and (edges.min() < 0 or edges.max() >= n):
        k = int(np.flatnonzero((edges < 0).any(axis=1) | (edges >= n).any(axis=1))[0])
        raise _err(where, "edges", f"row {k} names a vertex outside 0..{n - 1}: {edges[k].tolist()}")
    tr.edges = edges.astype(np.int64)
    m = tr.edges.shape[0]
    tr.time = _float_array(where, "time", tr.time, (T,))
    if T > 1 and np.any(np.diff(tr.time) < 0):
        k = int(np.flatnonzero(np.diff(tr.time) < 0)[0])
        raise _err(where, "time", f"decreases from frame {k} to {k + 1}")
    for key in _SCALARS:
        value = getattr(tr, key)
        if value is None:
            if key in _REQUIRED:
                raise _err(where, key, "missing")
            continue
        arr = np.asarray(value)
        if arr.shape != () or arr.dtype.kind not in "iuf" or not math.isfinite(float(arr)):
            raise _err(where, key, f"expected a finite number, got {value!r}")
        setattr(tr, key, float(arr))
    for key in _FORCE_SCALARS:
        value = getattr(tr, key)
        if value is not None and not (value > 0 or (key == "actuator_mass" and value == 0)):
            raise _err(where, key, f"must be positive, got {value}")
    if not tr.min_length < tr.max_length:
        raise _err(where, "max_length", f"must exceed min_length ({tr.min_length}), got {tr.max_length}")
    per_frame_shapes: dict[str, tuple[int | None, ...]] = {
        "com": (T, 3),
        "lengths": (T, m),
        "length_rates": (T, m),
    }
    for key, shape in per_frame_shapes.items():
        if getattr(tr, key) is not None:
            setattr(tr, key, _float_array(where, key, getattr(tr, key), shape))
    for key, shape in (("contacts", (T, n)), ("rolled", (T,))):
        value = getattr(tr, key)
        if value is not None:
            arr = np.asarray(value)
            if arr.dtype != bool:
                raise _err(where, key, f"expected booleans, got dtype {arr.dtype}")
            _check_shape(where, key, arr, shape)
            setattr(tr, key, arr)
    static: dict[str, tuple[int | None, ...]] = {"masses": (n,), "target_points": (None, 3), "waypoints": (None, 2)}
    for key, shape in static.items():
        if getattr(tr, key) is not None:
            setattr(tr, key, _float_array(where, key, getattr(tr, key), shape))
    if tr.masses is not None and np.any(tr.masses <= 0):
        raise _err(where, "masses", "must be positive")
    if tr.faces is not None:
        faces = np.asarray(tr.faces)
        if faces.dtype.kind not in "iu":
            raise _err(where, "faces", f"expected integer indices, got dtype {faces.dtype}")
        _check_shape(where, "faces", faces, (None, 3))
        tr.faces = faces.astype(np.int64)
    for key in _STRINGS:
        value = getattr(tr, key)
        if value is not None and not isinstance(value, str):
            raise _err(where, key, f"expected a string, got {type(value).__name__}")
    if tr.terrain is not None:
        try:
            terrain_from_spec(tr.terrain)
        except InputError as exc:
            raise _err(where, "terrain", str(exc)) from None
    for key, value in tr.extra.items():
        if key in _known_keys():
            raise _err(where, key, "an extra key may not reuse a standard key's name")
        if not isinstance(value, np.ndarray) or value.dtype.kind not in "biuf":
            raise _err(where, key, "extra keys hold numeric or boolean arrays")


def _known_keys() -> set[str]:
    return {f.name for f in fields(Trajectory)} | set(_META)


def _to_arrays(tr: Trajectory) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for f in fields(Trajectory):
        if f.name in ("extra", "complete"):
            continue
        value = getattr(tr, f.name)
        if value is None:
            continue
        out[f.name] = np.asarray(value) if not isinstance(value, str) else np.array(value)
    out["complete"] = np.array(bool(tr.complete))
    out["format_version"] = np.array(FORMAT_VERSION)
    out.update(tr.extra)
    return out


def save_trajectory(traj: Trajectory, path: str | os.PathLike[str]) -> Path:
    """Write ``traj`` to ``path`` atomically (temporary file in the same directory, fsync, rename).

    A reader, or a crash at any moment, sees either the old file or the new one.

    Raises
    ------
    TrajectoryError
        ``traj`` is malformed.
    """
    path = Path(path)
    traj.validate(str(path))
    _atomic_savez(path, _to_arrays(traj))
    return path


def _atomic_savez(path: Path, arrays: dict[str, np.ndarray]) -> None:
    with atomic_open(path, "wb") as fh:
        np.savez(fh, **arrays)  # type: ignore[arg-type]


def load_trajectory(path: str | os.PathLike[str]) -> Trajectory:
    """Read and validate a trajectory file.

    Raises
    ------
    TrajectoryError
        The file is missing, unreadable, not an ``.npz``, lacks a required key, or holds
        a key of the wrong shape, type or value; the message names the file and the key.
    """
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise TrajectoryError(f"{where}: no such file")
    data: dict[str, Any] = {}
    try:
        with np.load(path, allow_pickle=False) as npz:
            for key in npz.files:
                try:
                    data[key] = npz[key]
                except ValueError as exc:  # an object array: pickled data is refused
                    raise _err(where, key, f"cannot be read without pickle ({exc})") from None
    except TrajectoryError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        if not zipfile.is_zipfile(path):  # numpy would suggest unpickling it: never for a trajectory
            raise TrajectoryError(f"{where}: not a readable .npz trajectory (not a zip archive)") from None
        raise TrajectoryError(f"{where}: not a readable .npz trajectory ({exc})") from None
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise _err(where, missing[0], "missing (required: " + ", ".join(_REQUIRED) + ")")
    kwargs: dict[str, Any] = {}
    extra: dict[str, np.ndarray] = {}
    for key, arr in data.items():
        if key in _STRINGS:
            if arr.shape != () or arr.dtype.kind != "U":
                raise _err(where, key, "expected a string")
            kwargs[key] = str(arr[()])
        elif key in _SCALARS:
            kwargs[key] = arr[()] if arr.shape == () else arr
        elif key == "complete":
            kwargs["complete"] = bool(arr) if arr.shape == () else True
        elif key == "format_version":
            if arr.shape != () or arr.dtype.kind not in "iu" or int(arr) > FORMAT_VERSION:
                raise _err(where, key, f"unsupported format version {arr!r} (this larkit reads <= {FORMAT_VERSION})")
        elif key in _known_keys():
            kwargs[key] = arr
        else:
            extra[key] = arr
    return Trajectory(**kwargs, extra=extra).validate(where)


class _Buffer:
    """A growable array of rows (amortised O(1) append)."""

    def __init__(self, row: np.ndarray) -> None:
        self.data = np.empty((16, *row.shape), dtype=row.dtype)
        self.size = 0

    def append(self, row: np.ndarray) -> None:
        if self.size == self.data.shape[0]:
            grown = np.empty((2 * self.size, *self.data.shape[1:]), dtype=self.data.dtype)
            grown[: self.size] = self.data[: self.size]
            self.data = grown
        self.data[self.size] = row
        self.size += 1

    def view(self) -> np.ndarray:
        return self.data[: self.size]


class TrajectoryWriter:
    """Record a run frame by frame, keeping the file on disk readable at every moment.

    Parameters
    ----------
    path : path
        The ``.npz`` to write (its directory is created).
    robot : Robot
        Graph, limits and masses are stored; its positions are not a frame.
    task : str
        ``"locomotion"`` or ``"morph"`` (any string is accepted and stored).
    static : dict, optional
        Static keys: ``terrain`` (a Terrain, a spec dict or a JSON string),
        ``target_points``, ``faces``, ``waypoints``, ``mu`` (the friction coefficient
        of the task), or extra arrays.
    flush_every_s : float
        Rewrite the file at most this often (seconds) while appending; ``0`` flushes on
        every append, ``inf`` only on :meth:`flush`. Otherwise, when a rewrite takes long
        (big robots, long runs), the interval also stays above 4 times its duration.
        :meth:`close` always flushes.

    Notes
    -----
    ``lengths`` and ``com`` are computed from the positions. ``length_rates`` passed to
    :meth:`append` is the command that moved the robot from the previous frame to this
    one; it is stored in the previous row (row ``k`` applies from ``time[k]`` to
    ``time[k+1]``), and the last row is zero. Use the writer as a context manager so
    that an exception (including ``KeyboardInterrupt``) still flushes what was appended.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        robot: Robot,
        *,
        task: str,
        static: dict[str, Any] | None = None,
        flush_every_s: float = 1.0,
    ) -> None:
        if not flush_every_s >= 0:  # also refuses NaN; inf means only on flush() and close()
            raise InputError(f"flush_every_s: must be >= 0 seconds, got {flush_every_s}")
        self.path = Path(path)
        self.robot = robot
        self.flush_every_s = float(flush_every_s)
        lim = robot.limits
        self._static: dict[str, Any] = {
            "edges": robot.edges,
            "min_length": lim.min_length,
            "max_length": lim.max_length,
            "diameter": lim.diameter,
            "rate_limit": lim.rate_limit,
            "min_angle": lim.min_angle,
            "actuator_mass": lim.mass or None,
            "stiffness": lim.stiffness,
            "max_compression": lim.max_compression,
            "max_tension": lim.max_tension,
            "masses": robot.masses,
            "robot_name": robot.name,
            "task": task,
        }
        self._extra_static: dict[str, np.ndarray] = {}
        for key, value in (static or {}).items():
            if key == "terrain":
                if hasattr(value, "to_spec"):
                    value = value.to_spec()
                self._static["terrain"] = value if isinstance(value, str) else json.dumps(value)
            elif key in ("target_points", "faces", "waypoints"):
                self._static[key] = np.asarray(value)
            elif key == "mu":
                self._static["mu"] = None if value is None else float(value)
            elif key in _known_keys():
                raise InputError(f"static: key '{key}' is written by the writer itself")
            else:
                self._extra_static[key] = np.asarray(value)
        self._buf: dict[str, _Buffer] = {}
        self._rates_given = False
        self._last_flush = -math.inf
        self._flush_cost = 0.0
        self._closed = False
        self._result: Trajectory | None = None

    @property
    def n_frames(self) -> int:
        return self._buf["time"].size if "time" in self._buf else 0

    def _push(self, key: str, row: np.ndarray) -> None:
        buf = self._buf.get(key)
        if buf is None:
            buf = self._buf[key] = _Buffer(row)
        elif row.shape != buf.data.shape[1:]:
            raise InputError(f"append: '{key}' has shape {row.shape}, earlier frames had {buf.data.shape[1:]}")
        buf.append(row)

    def append(
        self,
        time: float,
        positions: np.ndarray,
        *,
        length_rates: np.ndarray | None = None,
        contacts: np.ndarray | None = None,
        rolled: bool = False,
        **per_frame: Any,
    ) -> None:
        """Append one frame; flushes to disk when ``flush_every_s`` has passed since the last flush.

        Parameters
        ----------
        time : float, seconds
        positions : ndarray (n, 3), metres
        length_rates : ndarray (m,), m/s, optional
            The command that took the robot from the previous frame to this one.
        contacts : ndarray (n,) bool, optional
            Given for every frame or never.
        rolled : bool
            Whether this frame was reached by a roll.
        **per_frame : array_like
            Any other per-frame record (same shape every frame), stored under its name.
        """
        if self._closed:
            raise InputError(f"{self.path}: append after close")
        pos = np.asarray(positions, dtype=np.float64)
        if pos.shape != (self.robot.n_vertices, 3) or not np.all(np.isfinite(pos)):
            raise InputError(f"append: positions must be a finite ({self.robot.n_vertices}, 3) array, got {pos.shape}")
        t = float(time)
        if not math.isfinite(t) or (self.n_frames and t < self._buf["time"].view()[-1]):
            raise InputError(f"append: time {t} must be finite and not before the previous frame")
        k = self.n_frames
        if length_rates is not None:
            rates = np.asarray(length_rates, dtype=np.float64).reshape(-1)
            if rates.shape != (self.robot.n_edges,) or not np.all(np.isfinite(rates)):
                raise InputError(f"append: length_rates must be finite of shape ({self.robot.n_edges},)")
            if k == 0:
                raise InputError("append: the first frame has no previous frame for length_rates to apply from")
        diff = pos[self.robot.edges[:, 0]] - pos[self.robot.edges[:, 1]]
        rows: dict[str, np.ndarray] = {
            "time": np.array(t),
            "positions": pos,
            "lengths": np.sqrt(np.einsum("ij,ij->i", diff, diff)),
            "com": self.robot.masses @ pos / np.sum(self.robot.masses),
            "rolled": np.array(bool(rolled)),
        }
        if contacts is not None:
            c = np.asarray(contacts)
            if c.shape != (self.robot.n_vertices,):
                raise InputError(f"append: contacts must have shape ({self.robot.n_vertices},), got {c.shape}")
            rows["contacts"] = c.astype(bool)
        for key, value in per_frame.items():
            if key in _known_keys():
                raise InputError(f"append: per-frame key '{key}' is a standard key")
            arr = np.asarray(value)
            if arr.dtype.kind not in "biuf":
                raise InputError(f"append: per-frame key '{key}' must be numeric or boolean")
            rows[key] = arr
        if k and set(rows) != set(self._buf) - {"length_rates"}:
            differ = sorted(set(rows) ^ (set(self._buf) - {"length_rates"}))
            raise InputError(f"append: frame {k} must give the same records as frame 0 (differs in {differ})")
        for key, row in rows.items():
            if key in self._buf and row.shape != self._buf[key].data.shape[1:]:
                raise InputError(
                    f"append: '{key}' has shape {row.shape}, earlier frames had {self._buf[key].data.shape[1:]}"
                )
        # length_rates row k-1 holds this command; row k is zero until the next frame comes.
        if k:
            if "length_rates" not in self._buf:
                self._buf["length_rates"] = _Buffer(np.zeros(self.robot.n_edges))
                for _ in range(k):
                    self._buf["length_rates"].append(np.zeros(self.robot.n_edges))
            if length_rates is not None:
                self._buf["length_rates"].view()[k - 1] = rates
                self._rates_given = True
        for key, row in rows.items():
            self._push(key, row)
        if "length_rates" in self._buf:
            self._buf["length_rates"].append(np.zeros(self.robot.n_edges))
        # Rewriting a big file takes time: flush at most every 4x the last flush's cost too,
        # so saving never takes more than ~20% of a run.
        every = max(self.flush_every_s, 4.0 * self._flush_cost) if self.flush_every_s > 0 else 0.0
        if _time.monotonic() - self._last_flush >= every:
            self.flush()

    def trajectory(self, *, complete: bool = False) -> Trajectory:
        """The frames appended so far as a :class:`Trajectory`."""
        if not self.n_frames:
            raise InputError(f"{self.path}: no frame appended yet")
        data = {key: buf.view().copy() for key, buf in self._buf.items()}
        if not self._rates_given:
            data.pop("length_rates", None)
        kwargs: dict[str, Any] = {k: v for k, v in data.items() if k in _known_keys()}
        kwargs.update({k: v for k, v in self._static.items() if v is not None})
        extra = {k: v for k, v in data.items() if k not in _known_keys()}
        extra.update(self._extra_static)
        return Trajectory(**kwargs, complete=complete, extra=extra)

    def flush(self) -> None:
        """Atomically rewrite the file with every frame appended so far (marked incomplete)."""
        start = _time.monotonic()
        if self.n_frames:
            save_trajectory(self.trajectory(complete=False), self.path)
        self._last_flush = _time.monotonic()
        self._flush_cost = self._last_flush - start

    def close(self) -> Trajectory:
        """Write the final file (marked complete) and return the trajectory."""
        if self._result is None:
            self._result = self.trajectory(complete=True)
            save_trajectory(self._result, self.path)
            self._closed = True
        return self._result

    def __enter__(self) -> TrajectoryWriter:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.close()
        elif self.n_frames:
            self.flush()  # keep what was computed; stays marked incomplete
            self._closed = True

    @classmethod
    def resume(
        cls, path: str | os.PathLike[str], robot: Robot | None = None, *, flush_every_s: float = 1.0
    ) -> TrajectoryWriter:
        """Reopen an (incomplete) trajectory file to append more frames to it.

        The frames already on disk are kept bit for bit; the caller continues from
        ``writer.trajectory().positions[-1]`` at time ``time[-1]``. ``robot`` defaults to
        the one recorded in the file. The static keys are taken from the file; an extra
        key whose first dimension is the number of frames counts as a per-frame record.
        """
        traj = load_trajectory(path)
        robot = robot if robot is not None else traj.robot(-1)
        if robot.n_vertices != traj.n_vertices or not np.array_equal(robot.edges, traj.edges):
            raise TrajectoryError(f"{path}: the robot does not match the trajectory's vertices and edges")
        static: dict[str, Any] = {k: getattr(traj, k) for k in ("terrain", "target_points", "faces", "waypoints")}
        static = {k: v for k, v in static.items() if v is not None}
        T = traj.n_frames
        per_frame = {k: v for k, v in traj.extra.items() if v.ndim >= 1 and v.shape[0] == T}
        static.update({k: v for k, v in traj.extra.items() if k not in per_frame})
        writer = cls(path, robot, task=traj.task or "", static=static, flush_every_s=flush_every_s)
        writer._static.update(
            {
                k: getattr(traj, k)
                for k in (
                    "min_length",
                    "max_length",
                    "diameter",
                    "rate_limit",
                    "min_angle",
                    *_FORCE_SCALARS,
                    "masses",
                    "robot_name",
                    "task",
                )
            }
        )
        diff = traj.positions[:, robot.edges[:, 0]] - traj.positions[:, robot.edges[:, 1]]
        records: dict[str, np.ndarray | None] = {
            "time": traj.time,
            "positions": traj.positions,
            "lengths": traj.lengths if traj.lengths is not None else np.linalg.norm(diff, axis=2),
            "com": traj.com
            if traj.com is not None
            else traj.positions.transpose(0, 2, 1) @ robot.masses / robot.masses.sum(),
            "rolled": traj.rolled if traj.rolled is not None else np.zeros(T, dtype=bool),
            "contacts": traj.contacts,
            "length_rates": traj.length_rates,
            **per_frame,
        }
        for key, arr in records.items():
            if arr is None:
                continue
            buf = _Buffer(arr[0])
            for row in arr:
                buf.append(row)
            writer._buf[key] = buf
        writer._rates_given = traj.length_rates is not None
        return writer
