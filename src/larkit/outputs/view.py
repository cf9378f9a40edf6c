"""Read what the outputs need from a trajectory, deriving what it does not carry.

Every output (figures, animations, the viewer, the command export) takes *any* object
holding the keys of the trajectory format (``docs/trajectory-format.md``) as attributes
(a :class:`larkit.trajectory.Trajectory`) or as items (a ``dict``, an ``np.load`` result).
:func:`view` checks it once, with the one validation of the trajectory format
(:meth:`larkit.trajectory.Trajectory.validate`, through :func:`as_trajectory`), so a
malformed trajectory gives one clear :class:`~larkit.errors.InputError` instead of a
traceback from inside matplotlib, and fills in what it does not carry.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from ..errors import InputError
from ..trajectory import Trajectory

__all__ = [
    "TrajectoryView",
    "as_trajectory",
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


def _terrain_spec(value: Any) -> Any:
    """A terrain given as a Terrain or a spec dict, as the JSON string a Trajectory holds."""
    if hasattr(value, "to_spec"):
        return json.dumps(value.to_spec())
    if isinstance(value, Mapping):
        return json.dumps(dict(value))
    return value


def as_trajectory(traj: Any) -> Trajectory:
    """``traj`` (a Trajectory, a mapping or an ``np.load`` result) as a validated :class:`Trajectory`.

    The one validation of a trajectory (:meth:`larkit.trajectory.Trajectory.validate`);
    a Trajectory passed in is copied, not changed. Two conventions of recorded runs are
    read first: a stored ``rate_limit`` of inf or 0 means unlimited, and a terrain may be
    given as a :class:`~larkit.terrain.Terrain` or its spec dict.

    Raises
    ------
    InputError
        A missing key or a key of the wrong shape, type or value (the message names it).
    """
    if isinstance(traj, Trajectory):
        tr = replace(traj, extra=dict(traj.extra))
    else:
        names = {f.name for f in fields(Trajectory)} - {"extra"}
        kwargs = {k: v for k in names if (v := _get(traj, k)) is not None}
        missing = [k for k in ("positions", "edges", "time", "min_length", "max_length", "diameter") if k not in kwargs]
        if missing:
            raise InputError(f"trajectory: key '{missing[0]}': missing")
        keys = traj.keys() if isinstance(traj, Mapping) else getattr(traj, "files", [])
        extra = {k: np.asarray(traj[k]) for k in keys if k not in names and k != "format_version"}
        kwargs["complete"] = bool(kwargs.get("complete", True))
        tr = Trajectory(**kwargs, extra=extra)
    rate = tr.rate_limit
    if rate is not None and isinstance(rate, int | float | np.number) and not (rate > 0 and np.isfinite(rate)):
        tr.rate_limit = None  # a stored inf or 0 means "unlimited"
    tr.terrain = _terrain_spec(tr.terrain)
    return tr.validate("trajectory")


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
    scene : larkit.scene.Scene or None
        The planning scene the run was in (its obstacles are drawn), from key ``scene``.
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
    scene: Any = None

    @property
    def obstacles(self) -> tuple[Any, ...]:
        """The scene's obstacles (Box, Cylinder); empty without a scene."""
        return () if self.scene is None else tuple(self.scene.obstacles)

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edges.shape[0])


def view(traj: Any) -> TrajectoryView:
    """Check ``traj`` (see :func:`as_trajectory`) and return a :class:`TrajectoryView` of it
    (cheap when already one)."""
    if isinstance(traj, TrajectoryView):
        return traj
    if traj is None:
        raise InputError("trajectory: got None")
    tr = as_trajectory(traj)
    positions, edges, time = tr.positions, tr.edges, tr.time
    T, n = positions.shape[:2]
    if n < 2:
        raise InputError(f"trajectory: key 'positions': needs at least 2 vertices, got shape {positions.shape}")
    lengths = tr.lengths
    if lengths is None:
        lengths = np.linalg.norm(positions[:, edges[:, 0]] - positions[:, edges[:, 1]], axis=2)
    rates = tr.length_rates
    if rates is None:
        rates = np.zeros((T, edges.shape[0]))
        if T > 1:
            dt = np.diff(time)
            # A frame at the same time as the previous one (a roll) has no commanded rate.
            with np.errstate(divide="ignore", invalid="ignore"):
                rates[:-1] = np.where(dt[:, None] > 0, np.diff(lengths, axis=0) / dt[:, None], 0.0)
    com = tr.com
    if com is None:
        w = np.ones(n) if tr.masses is None else tr.masses
        com = np.einsum("tnk,n->tk", positions, w / w.sum())
    # inf (no pair sharing no joint) and NaN (not measured at that frame) are legitimate here.
    clearance = tr.extra.get("min_clearance")
    if clearance is not None:
        clearance = np.asarray(clearance, dtype=np.float64)
        if clearance.shape != (T,):
            raise InputError(f"trajectory: key 'min_clearance': expected shape ({T},), got {clearance.shape}")
    return TrajectoryView(
        positions=positions,
        edges=edges,
        time=time,
        lengths=lengths,
        length_rates=rates,
        com=com,
        min_length=float(tr.min_length),
        max_length=float(tr.max_length),
        diameter=float(tr.diameter),
        rate_limit=tr.rate_limit,
        min_clearance=clearance,
        target_points=tr.target_points,
        faces=tr.faces,
        waypoints=tr.waypoints,
        contacts=tr.contacts,
        task=tr.task,
        robot_name=tr.robot_name,
        terrain=_terrain(tr.terrain),
        scene=_scene(tr.scene),
    )


def _scene(value: Any) -> Any:
    """The recorded scene (its JSON string, a spec dict, or a Scene); None when absent."""
    if value is None or hasattr(value, "obstacles"):
        return value
    from ..scene import scene_from_spec

    try:
        return scene_from_spec(value, "scene")
    except InputError as exc:
        raise InputError(f"trajectory: key 'scene': {exc}") from None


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
            raise InputError(f"trajectory: key 'terrain': {exc}") from None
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
