"""Read what the outputs need from a trajectory, deriving what it does not carry.

Every output (figures, animations, the viewer, the command export) takes *any* object
holding the keys of the trajectory format (``docs/trajectory-format.md``) as attributes
(a :class:`larkit.trajectory.Trajectory`) or as items (a ``dict``, an ``np.load`` result).
The helpers here check shapes once, so a malformed trajectory gives one clear
:class:`~larkit.errors.InputError` instead of a traceback from inside matplotlib.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = [
    "TrajectoryView",
    "min_clearance_history",
    "nonadjacent_pairs",
    "segment_distances",
    "view",
]


def _get(traj: Any, name: str) -> Any:
    if isinstance(traj, Mapping):
        value = traj.get(name)
    elif hasattr(traj, "files") and hasattr(traj, "__getitem__"):  # np.lib.npyio.NpzFile
        value = traj[name] if name in traj.files else None
    else:
        value = getattr(traj, name, None)
        extra = getattr(traj, "extra", None)  # Trajectory keeps keys beyond the format's here
        if value is None and isinstance(extra, Mapping):
            value = extra.get(name)
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    return value


def _scalar(traj: Any, name: str, *, required: bool) -> float | None:
    value = _get(traj, name)
    if value is None:
        if required:
            raise InputError(f"trajectory: missing required field '{name}'")
        return None
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InputError(f"trajectory field '{name}': expected a number, got {value!r}") from None
    if not np.isfinite(out):
        raise InputError(f"trajectory field '{name}': must be finite, got {out}")
    return out


def _array(
    traj: Any, name: str, shape: tuple[int | None, ...], *, required: bool, dtype: Any = np.float64, finite: bool = True
) -> Any:
    value = _get(traj, name)
    if value is None:
        if required:
            raise InputError(f"trajectory: missing required field '{name}'")
        return None
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise InputError(f"trajectory field '{name}': not a numeric array ({exc})") from None
    want = tuple("*" if s is None else s for s in shape)
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)):
        raise InputError(f"trajectory field '{name}': expected shape {want}, got {arr.shape}")
    if arr.dtype.kind == "f" and finite:
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            raise InputError(f"trajectory field '{name}'{list(bad[0])}: value is not finite")
    return arr


@dataclass(frozen=True)
class TrajectoryView:
    """A checked, read-only view of a trajectory with every derived quantity filled in.

    Attributes
    ----------
    positions : ndarray, shape (T, n, 3)
        Vertex positions (m).
    edges : ndarray, shape (m, 2), int64
    time : ndarray, shape (T,)
        Time of each frame (s).
    lengths : ndarray, shape (T, m)
        Actuator lengths (m): recorded, or computed from ``positions``.
    length_rates : ndarray, shape (T, m)
        Actuator rates (m/s): recorded, or the forward difference of ``lengths`` (row k
        is the rate applied from ``time[k]`` to ``time[k+1]``; the last row is zero).
    com : ndarray, shape (T, 3)
        Centre of mass (m): recorded, or the mass-weighted mean of the vertices.
    min_length, max_length, diameter : float
        Actuator limits (m).
    rate_limit : float or None
        Largest ``|L_dot|`` (m/s), ``None`` when unlimited.
    min_clearance : ndarray, shape (T,), or None
        Recorded smallest distance between actuators sharing no joint (m); see
        :func:`min_clearance_history` to compute it when absent.
    target_points, faces, waypoints : ndarray or None
        Morph target cloud ``(k, 3)``, outer mesh ``(f, 3)``, locomotion waypoints ``(w, 2)``.
    task, robot_name : str or None
    terrain : larkit.terrain.Terrain or None
        The ground ``z = h(x, y)``; ``None`` is the flat plane ``z = 0``.
    """

    def ground_height(self, xy: np.ndarray) -> np.ndarray:
        """Ground height (m) under points ``xy`` of shape (k, 2): shape (k,)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if self.terrain is None:
            return np.zeros(len(xy))
        return np.asarray(self.terrain.height(xy), dtype=np.float64)

    positions: np.ndarray
    edges: np.ndarray
    time: np.ndarray
    lengths: np.ndarray
    length_rates: np.ndarray
    com: np.ndarray
    min_length: float
    max_length: float
    diameter: float
    rate_limit: float | None
    min_clearance: np.ndarray | None
    target_points: np.ndarray | None
    faces: np.ndarray | None
    waypoints: np.ndarray | None
    contacts: np.ndarray | None
    task: str | None
    robot_name: str | None
    terrain: Any = None

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edges.shape[0])


def view(traj: Any) -> TrajectoryView:
    """Check ``traj`` and return a :class:`TrajectoryView` of it (cheap when already one)."""
    if isinstance(traj, TrajectoryView):
        return traj
    if traj is None:
        raise InputError("trajectory: got None")
    positions = _array(traj, "positions", (None, None, 3), required=True)
    T, n = positions.shape[:2]
    if T < 1 or n < 2:
        raise InputError(
            f"trajectory field 'positions': needs at least 1 frame of 2 vertices, got shape {positions.shape}"
        )
    edges = _array(traj, "edges", (None, 2), required=True, dtype=np.int64)
    out = np.argwhere((edges < 0) | (edges >= n))
    if out.size:
        k, s = out[0]
        raise InputError(f"trajectory field 'edges'[{k}]: vertex {edges[k, s]} does not exist (n = {n})")
    m = edges.shape[0]
    time = _array(traj, "time", (T,), required=True)
    if T > 1 and np.any(np.diff(time) < 0):
        k = int(np.flatnonzero(np.diff(time) < 0)[0])
        raise InputError(f"trajectory field 'time'[{k + 1}]: times must not decrease ({time[k]} then {time[k + 1]})")
    min_length = _scalar(traj, "min_length", required=True)
    max_length = _scalar(traj, "max_length", required=True)
    diameter = _scalar(traj, "diameter", required=True)
    rate_limit = _scalar(traj, "rate_limit", required=False)
    if rate_limit is not None and not (rate_limit > 0 and np.isfinite(rate_limit)):
        rate_limit = None  # a stored inf or 0 means "unlimited"

    lengths = _array(traj, "lengths", (T, m), required=False)
    if lengths is None:
        lengths = np.linalg.norm(positions[:, edges[:, 0]] - positions[:, edges[:, 1]], axis=2)
    rates = _array(traj, "length_rates", (T, m), required=False)
    if rates is None:
        rates = np.zeros((T, m))
        if T > 1:
            dt = np.diff(time)
            # A frame at the same time as the previous one (a roll) has no commanded rate.
            with np.errstate(divide="ignore", invalid="ignore"):
                rates[:-1] = np.where(dt[:, None] > 0, np.diff(lengths, axis=0) / dt[:, None], 0.0)
    com = _array(traj, "com", (T, 3), required=False)
    if com is None:
        masses = _array(traj, "masses", (n,), required=False)
        w = np.ones(n) if masses is None else masses
        com = np.einsum("tnk,n->tk", positions, w / w.sum())
    target = _array(traj, "target_points", (None, 3), required=False)
    faces = _array(traj, "faces", (None, 3), required=False, dtype=np.int64)
    waypoints = _array(traj, "waypoints", (None, 2), required=False)
    contacts = _array(traj, "contacts", (T, n), required=False, dtype=bool)
    # inf (no pair sharing no joint) and NaN (not measured at that frame) are legitimate here.
    clearance = _array(traj, "min_clearance", (T,), required=False, finite=False)
    task = _get(traj, "task")
    name = _get(traj, "robot_name")
    terrain = _terrain(_get(traj, "terrain"))
    return TrajectoryView(
        positions=positions,
        edges=edges,
        time=time,
        lengths=lengths,
        length_rates=rates,
        com=com,
        min_length=float(min_length),  # type: ignore[arg-type]
        max_length=float(max_length),  # type: ignore[arg-type]
        diameter=float(diameter),  # type: ignore[arg-type]
        rate_limit=rate_limit,
        min_clearance=clearance,
        target_points=target,
        faces=faces,
        waypoints=waypoints,
        contacts=contacts,
        task=None if task is None else str(task),
        robot_name=None if name is None else str(name),
        terrain=terrain,
    )


def _terrain(value: Any) -> Any:
    """The recorded terrain (a spec dict, its JSON string, or a Terrain); None when flat or absent."""
    if value is None:
        return None
    if hasattr(value, "height"):
        terrain = value
    else:
        from ..terrain import terrain_from_spec

        try:
            terrain = terrain_from_spec(value)
        except InputError as exc:
            raise InputError(f"trajectory field 'terrain': {exc}") from None
    spec = terrain.to_spec() if hasattr(terrain, "to_spec") else {}
    if spec.get("type") == "flat" and not spec.get("z0"):
        return None  # the default ground: keep the plain z = 0 drawing
    return terrain


def segment_distances(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Smallest distance between segments ``p1 q1`` and ``p2 q2`` (eq. 2), broadcast.

    A shape-preserving front to :func:`larkit.constraints.segment_distance` (the
    constraint layer's exact distance) for the figures' per-frame clearance.

    Parameters
    ----------
    p1, q1, p2, q2 : ndarray, shape (..., 3)
        Segment end points (m); broadcast together.

    Returns
    -------
    ndarray, shape (...)
    """
    from ..constraints import segment_distance

    arrays = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (p1, q1, p2, q2)))
    shape = arrays[0].shape[:-1]
    flat = [v.reshape(-1, 3) for v in arrays]
    return segment_distance(*flat).distance.reshape(shape)


def nonadjacent_pairs(edges: np.ndarray) -> np.ndarray:
    """Index pairs ``(a, b)``, ``a < b``, of actuators sharing no joint: shape (p, 2)."""
    m = len(edges)
    ia, ib = np.triu_indices(m, k=1)
    ea, eb = edges[ia], edges[ib]
    share = (ea[:, :1] == eb).any(axis=1) | (ea[:, 1:] == eb).any(axis=1)
    return np.stack([ia[~share], ib[~share]], axis=1)


def min_clearance_history(tv: TrajectoryView) -> np.ndarray:
    """Smallest distance between actuators sharing no joint, per frame (m), shape (T,).

    Uses the trajectory's recorded ``min_clearance`` when present; otherwise computes it
    frame by frame with :func:`larkit.constraints.clearance.min_clearance`, the routine the
    controller records it with. Frames of a robot with no non-adjacent pair give ``inf``.
    """
    if tv.min_clearance is not None:
        return tv.min_clearance
    from ..constraints.clearance import min_clearance

    return np.array([min_clearance(p, tv.edges, tv.diameter) for p in tv.positions])
