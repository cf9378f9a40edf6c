"""The independent trajectory checker behind ``larkit check``.

It re-derives every constraint of Definition 1 (and the ground, the joint angles and the
actuator rate limit) from a trajectory's positions alone, sharing no code with
``larkit.constraints`` beyond numpy and the terrain height fields: lengths from
coordinates, clearance from its own segment distance (the minimum of the four
endpoint-to-segment distances and, when both lines' closest points are interior, the
line-to-line distance; a different route from the constraint layer's), joint angles by
``arccos``. Small robots check every pair of actuators in every frame (computing the
exact distance only for pairs whose midpoint bound ``|c_a - c_b| - h_a - h_b`` could make
them the frame's closest pair or a violation); large ones use
their own broad phase (a k-d tree over points sampled along the actuators, see
:func:`_near_pairs`), which never drops a pair closer than its threshold.

A constraint value ``g`` counts as satisfied when ``g >= -atol``, ``atol`` by default
``TOL.feasibility_atol`` (1 micrometre, or 1e-6 rad, or 1e-6 m/s).
"""

from __future__ import annotations

import math
import sys
import types
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .check_common import (
    _ALL_PAIRS_MAX,
    ClassResult,
    _disjoint_pairs,
    _incident_angle_triples,
    _near_pairs,
    point_segment_distance,
    segment_pair_distance,
)
from .errors import InputError
from .terrain import terrain_from_spec
from .tolerances import TOL
from .trajectory import Trajectory

__all__ = ["CheckReport", "ClassResult", "check_trajectory", "point_segment_distance", "segment_pair_distance"]

#: Pair evaluations per vectorised batch (bounds memory).
_BATCH = 400_000


@dataclass(frozen=True)
class CheckReport:
    """Every constraint class checked over a trajectory.

    Attributes
    ----------
    results : list of ClassResult
    n_frames : int
    atol : float
    complete : bool
        Whether the run that wrote the trajectory finished.
    source : str
    """

    results: list[ClassResult]
    n_frames: int
    atol: float
    complete: bool = True
    source: str = ""
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.results)

    def __getitem__(self, name: str) -> ClassResult:
        for r in self.results:
            if r.name == name:
                return r
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "ok": self.ok,
            "n_frames": self.n_frames,
            "atol": self.atol,
            "complete": self.complete,
            "notes": self.notes,
            "constraints": [
                {
                    "name": r.name,
                    "ok": r.ok,
                    "worst": r.worst if math.isfinite(r.worst) else None,
                    "unit": r.unit,
                    "frame": r.frame,
                    "members": list(r.members),
                    "where": r.where,
                    "n_violations": r.n_violations,
                }
                for r in self.results
            ],
        }

    def format_table(self) -> str:
        head = f"{self.source or 'trajectory'}: {self.n_frames} frames" + ("" if self.complete else " (incomplete run)")
        lines = [head, f"  {'constraint':<19} {'worst g':>13}  {'frame':>6}  {'status':<9} where"]
        for r in self.results:
            status = "ok" if r.ok else f"VIOLATED ({r.n_violations})"
            lines.append(f"  {r.name:<19} {r.worst:>11.4g} {r.unit:<4}{r.frame:>5}  {status:<9} {r.where}")
        lines += [f"  note: {n}" for n in self.notes]
        verdict = "feasible" if self.ok else "INFEASIBLE"
        lines.append(f"  {verdict} (tolerance {self.atol:g})")
        return "\n".join(lines)


def _result(name: str, g: np.ndarray, members: np.ndarray, describe: Any, atol: float, unit: str = "m") -> ClassResult:
    """``g`` is ``(T, k)``; ``members`` is ``(k, c)``."""
    if g.size == 0:
        return ClassResult(name, math.inf, 0, (), "nothing to check", True, 0, unit)
    flat = int(np.argmin(g))
    f, k = divmod(flat, g.shape[1])
    worst = float(g[f, k])
    mem = tuple(int(v) for v in members[k])
    return ClassResult(name, worst, f, mem, describe(mem), worst >= -atol, int(np.sum(g < -atol)), unit)


def _clearance(traj: Trajectory, atol: float, notes: list[str]) -> ClassResult:
    edges, P, diam = traj.edges, traj.positions, traj.diameter
    m = edges.shape[0]
    describe = _pair_describer(edges)
    if m * (m - 1) // 2 <= _ALL_PAIRS_MAX:
        a, b = np.triu_indices(m, 1)
        sel = _disjoint_pairs(edges, a, b)
        a, b = a[sel], b[sel]
        if a.size == 0:
            return ClassResult("clearance", math.inf, 0, (), "no pair of actuators without a shared joint", True, 0)
        per = max(1, _BATCH // a.size)
        worst, frame, pair, count = math.inf, 0, (0, 0), 0
        for f0 in range(0, P.shape[0], per):  # batches of frames
            X = P[f0 : f0 + per]
            # Exact distances only where they can matter. With c, h the midpoints and half
            # lengths, |c_a - c_b| - h_a - h_b <= d <= |c_a - c_b|: a pair whose lower bound
            # exceeds both the frame's smallest |c_a - c_b| and the diameter is neither the
            # frame's closest pair nor a violation.
            c = 0.5 * (X[:, edges[:, 0]] + X[:, edges[:, 1]])
            h = 0.5 * np.linalg.norm(X[:, edges[:, 0]] - X[:, edges[:, 1]], axis=2)
            cd = np.linalg.norm(c[:, a] - c[:, b], axis=2)
            upper = cd.min(axis=1, keepdims=True)
            need_f, need_k = np.nonzero(cd - h[:, a] - h[:, b] <= np.maximum(upper, diam) + 1e-9)
            ia, ib = a[need_k], b[need_k]
            g = (
                segment_pair_distance(
                    X[need_f, edges[ia, 0]], X[need_f, edges[ia, 1]], X[need_f, edges[ib, 0]], X[need_f, edges[ib, 1]]
                )
                - diam
            )
            count += int(np.sum(g < -atol))
            i = int(np.argmin(g))
            if g[i] < worst:
                worst, frame, pair = float(g[i]), f0 + int(need_f[i]), (int(ia[i]), int(ib[i]))
        return ClassResult("clearance", worst, frame, pair, describe(pair), worst >= -atol, count)
    # large robot: per frame, pairs within a search radius (grown until one is found)
    worst, frame, pair, count = math.inf, 0, (0, 0), 0
    base = max(diam, 1e-3)
    for f in range(P.shape[0]):  # frames, each vectorised over actuators
        radius = base + 4 * atol
        while True:
            pairs = _near_pairs(P[f], edges, radius)
            if pairs.size:
                ea, eb = edges[pairs[:, 0]], edges[pairs[:, 1]]
                d = segment_pair_distance(P[f, ea[:, 0]], P[f, ea[:, 1]], P[f, eb[:, 0]], P[f, eb[:, 1]])
                # every pair left out is at least `radius` apart: the minimum is exact once <= radius
                if d.min() <= radius:
                    break
            radius *= 4.0
        i = int(np.argmin(d))
        count += int(np.sum(d - diam < -atol))
        if d[i] - diam < worst:
            worst, frame, pair = float(d[i]) - diam, f, (int(pairs[i, 0]), int(pairs[i, 1]))
    notes.append(f"clearance on {m} actuators: own broad phase (sampled k-d tree) per frame")
    return ClassResult("clearance", worst, frame, pair, describe(pair), worst >= -atol, count)


def _pair_describer(edges: np.ndarray) -> Any:
    def describe(mem: tuple[int, ...]) -> str:
        if len(mem) < 2:
            return ""
        a, b = mem[:2]
        return f"actuators {a} ({edges[a, 0]}-{edges[a, 1]}) and {b} ({edges[b, 0]}-{edges[b, 1]})"

    return describe


def check_trajectory(traj: Trajectory, atol: float = TOL.feasibility_atol, *, between: bool = True) -> CheckReport:
    """Check every frame of ``traj`` against every constraint class.

    Parameters
    ----------
    traj : Trajectory
    atol : float
        A value ``g >= -atol`` counts as satisfied (m, rad or m/s).
    between : bool
        Also check every transition between frames (:mod:`larkit.check_between`):
        ``min_length_between``, ``clearance_between``, ``ground_between``,
        ``angle_between``, ``rate_from_positions``, and for rolls ``roll_lengths``,
        ``roll_rigid``, ``roll_lands``.

    Returns
    -------
    CheckReport
        ``min_length``, ``max_length``, ``clearance`` and ``ground`` always; ``angle``
        when ``min_angle > 0``; ``rate_limit`` when the trajectory has ``length_rates``
        and ``rate_limit``; ``obstacle`` when the trajectory records a ``scene``
        (:mod:`larkit.check_obstacles`). The ground is the recorded terrain (flat ``z = 0`` if none),
        skipped when the trajectory's extra key ``ground`` is False.

    Raises
    ------
    InputError
        ``atol`` is negative or not finite, or the trajectory is malformed.
    """
    if not (math.isfinite(atol) and atol >= 0):
        raise InputError(f"atol: must be a finite number >= 0, got {atol}")
    traj.validate()
    P, edges = traj.positions, traj.edges
    T, n = P.shape[:2]
    notes: list[str] = []
    edge_name = [f"actuator {k} ({i}-{j})" for k, (i, j) in enumerate(edges.tolist())]

    def one_edge(mem: tuple[int, ...]) -> str:
        return edge_name[mem[0]]

    diff = P[:, edges[:, 0]] - P[:, edges[:, 1]]
    L = np.sqrt(np.sum(diff * diff, axis=2))
    members_e = np.arange(edges.shape[0])[:, None]
    results = [
        _result("min_length", L - traj.min_length, members_e, one_edge, atol),
        _result("max_length", traj.max_length - L, members_e, one_edge, atol),
        _clearance(traj, atol, notes),
    ]
    ground = traj.extra.get("ground")
    if ground is not None and not bool(np.asarray(ground).reshape(-1)[0]):
        notes.append("ground not checked: the run did not enforce it")
    else:
        flat = P.reshape(-1, 3)
        terrain = terrain_from_spec(traj.terrain) if traj.terrain is not None else None
        h = np.zeros(flat.shape[0]) if terrain is None else np.asarray(terrain.height(flat[:, :2]))
        g = (flat[:, 2] - h).reshape(T, n)
        results.append(_result("ground", g, np.arange(n)[:, None], lambda mem: f"vertex {mem[0]}", atol))
    if traj.scene is not None:  # obstacles: their own independent check (check_obstacles.py)
        from .check_obstacles import obstacle_check
        from .scene import scene_from_spec

        obstacles = scene_from_spec(traj.scene, "scene").obstacles
        if obstacles:
            g, mem = obstacle_check(P, edges, traj.diameter, obstacles)
            results.append(_result("obstacle", g, mem, lambda m: f"{edge_name[m[0]]} and obstacle {m[1]}", atol))
    if traj.min_angle:
        tri = _incident_angle_triples(edges, n)
        u = P[:, tri[:, 3]] - P[:, tri[:, 0]]
        v = P[:, tri[:, 4]] - P[:, tri[:, 0]]
        nu, nv = np.linalg.norm(u, axis=2), np.linalg.norm(v, axis=2)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.sum(u * v, axis=2) / (nu * nv)
        ang = np.where((nu > 0) & (nv > 0), np.arccos(np.clip(cos, -1.0, 1.0)), 0.0)

        def angle_where(mem: tuple[int, ...]) -> str:
            return f"vertex {mem[0]} between {edge_name[mem[1]]} and {edge_name[mem[2]]}"

        results.append(_result("angle", ang - traj.min_angle, tri[:, :3], angle_where, atol, "rad"))
    if traj.length_rates is not None and traj.rate_limit is not None:
        g = traj.rate_limit - np.abs(traj.length_rates)
        results.append(_result("rate_limit", g, members_e, one_edge, atol, "m/s"))
    if between:  # every transition too (none in one frame: its classes are then empty, listed all the same)
        from .check_between import check_between

        results.extend(check_between(traj, atol, notes))
    return CheckReport(results, T, atol, traj.complete, "", notes)


class _CallableModule(types.ModuleType):
    """``larkit.check(traj)``: the module is also the function, so the top-level name works
    whether or not ``larkit.check`` was imported as a module first."""

    def __call__(self, traj: Trajectory, atol: float = TOL.feasibility_atol) -> CheckReport:
        return check_trajectory(traj, atol)


sys.modules[__name__].__class__ = _CallableModule
