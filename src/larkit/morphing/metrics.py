"""Distances between a target point cloud and the robot's outer surface (paper §V results).

- target -> robot: the exact distance of every target point to the outer mesh
  (:func:`larkit.morphing.projection.closest_points`);
- robot -> target: the distance of points spread uniformly over the outer mesh (a fixed
  seeded sample, plus the mesh vertices) to the nearest target point.

``chamfer_distance`` is the mean of the two directions' mean distances (m, not squared);
``hausdorff_distance`` the larger of the two directions' largest distances (m). The
robot -> target direction measures distance to the target's *sample points*, so it is
biased up by about half their spacing; it also uses a finite sample of the robot surface,
so its maximum is a lower bound of the true one-sided Hausdorff distance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .projection import closest_points
from .targets import sample_surface

__all__ = ["ShapeDistances", "shape_distances", "surface_samples"]

#: Seed of the robot-surface sample, fixed so that metrics are deterministic.
_SAMPLE_SEED = 12345


@dataclass(frozen=True)
class ShapeDistances:
    """Chamfer and Hausdorff distances (m) with their one-sided parts."""

    chamfer: float
    hausdorff: float
    target_to_robot_mean: float
    robot_to_target_mean: float
    target_to_robot_max: float
    robot_to_target_max: float


def surface_samples(positions: np.ndarray, faces: np.ndarray, n: int) -> np.ndarray:
    """``n`` points uniform over the mesh (fixed seed) followed by the mesh's vertices, ``(n + v, 3)``."""
    verts = np.unique(np.asarray(faces).reshape(-1))
    pts = sample_surface(positions, faces, n, np.random.default_rng(_SAMPLE_SEED), where="outer mesh")
    return np.vstack([pts, positions[verts]])


def shape_distances(
    target: np.ndarray,
    positions: np.ndarray,
    faces: np.ndarray,
    *,
    n_samples: int | None = None,
    target_tree: cKDTree | None = None,
    target_sqdist: np.ndarray | None = None,
) -> ShapeDistances:
    """Chamfer (both ways) and Hausdorff distances between target points and the outer mesh.

    Parameters
    ----------
    target : ndarray, shape (k, 3)
    positions : ndarray, shape (n, 3)
    faces : ndarray, shape (f, 3), int
        The outer mesh (robot vertex indices).
    n_samples : int, optional
        Robot-surface samples; default ``max(k, 1000)``.
    target_tree : scipy.spatial.cKDTree, optional
        A tree over ``target`` (reuse it across iterations).
    target_sqdist : ndarray, shape (k,), optional
        Squared target -> mesh distances when already known (the morph's projection).

    Returns
    -------
    ShapeDistances
    """
    q = np.asarray(target, dtype=np.float64)
    if target_sqdist is None:
        target_sqdist = closest_points(q, positions, faces).sqdist
    d_tr = np.sqrt(np.maximum(target_sqdist, 0.0))
    tree = target_tree if target_tree is not None else cKDTree(q)
    samples = surface_samples(positions, faces, n_samples if n_samples is not None else max(len(q), 1000))
    d_rt, _ = tree.query(samples)
    return ShapeDistances(
        chamfer=0.5 * (float(d_tr.mean()) + float(d_rt.mean())),
        hausdorff=max(float(d_tr.max()), float(d_rt.max())),
        target_to_robot_mean=float(d_tr.mean()),
        robot_to_target_mean=float(d_rt.mean()),
        target_to_robot_max=float(d_tr.max()),
        robot_to_target_max=float(d_rt.max()),
    )
