"""Placing the target well before morphing: the paper's local-minimum problem, attacked.

The paper (§V) notes its morph "is susceptible to local minima" and leaves the
initialisation to future work. ``placement="aligned"`` chooses the target's pose and size
by an *upright similarity ICP* between the target and the robot's outer surface:

    q' = s Rz(theta) q + t,    t_z fixed so that the target rests on the ground (min z = 0)

Rotations are about the vertical only, so a target keeps the orientation it was given
(an L stays standing, a table stays on its legs) and the ground stays beneath it.
Each ICP iteration pairs every target point with its closest point on the robot's
mesh *and* every robot-surface sample with its nearest target point (symmetric pairs, so
the scale cannot collapse), then solves the closed-form least-squares similarity.
Several starting yaws are tried (multiples of 45 degrees and the alignment of the
horizontal principal axes, with both signs) on a subsample, and the best by symmetric
Chamfer distance is refined on all points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .metrics import surface_samples
from .projection import closest_points

__all__ = ["Similarity", "align_target", "upright_similarity_fit"]

#: Points spread over the robot's outer mesh for the robot -> target pairs of the ICP.
_ROBOT_SAMPLES = 1000


@dataclass(frozen=True)
class Similarity:
    """``q' = scale * Rz(yaw) q + [tx, ty, 0]`` for a target already resting on ``z = 0``."""

    scale: float
    yaw: float
    translation: np.ndarray  # (3,), z component 0
    chamfer: float  # symmetric mean distance at the fit (m)

    def apply(self, q: np.ndarray) -> np.ndarray:
        """Transform target points ``(k, 3)``."""
        q = np.asarray(q, dtype=np.float64)
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        x = c * q[:, 0] - s * q[:, 1]
        y = s * q[:, 0] + c * q[:, 1]
        return np.column_stack([x, y, q[:, 2]]) * self.scale + self.translation


def upright_similarity_fit(
    src: np.ndarray, dst: np.ndarray, *, scale: float | None = None
) -> tuple[float, float, np.ndarray]:
    """Least-squares ``(s, theta, t_xy)`` minimising ``sum ||s Rz(theta) src_i + t - dst_i||^2``, ``t_z = 0``.

    Parameters
    ----------
    src, dst : ndarray, shape (p, 3)
        Paired points; ``src`` already shifted so that the target rests on ``z = 0``.
    scale : float, optional
        Keep this scale instead of fitting it.

    Returns
    -------
    s : float
    theta : float (rad)
    t : ndarray, shape (3,), ``t[2] = 0``
    """
    ms = src[:, :2].mean(axis=0)
    md = dst[:, :2].mean(axis=0)
    a = src[:, :2] - ms
    b = dst[:, :2] - md
    theta = float(
        np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    )
    c, s_ = np.cos(theta), np.sin(theta)
    ra = np.column_stack([c * a[:, 0] - s_ * a[:, 1], s_ * a[:, 0] + c * a[:, 1]])
    if scale is None:
        num = float(np.sum(ra * b) + np.sum(src[:, 2] * dst[:, 2]))
        den = float(np.sum(a * a) + np.sum(src[:, 2] ** 2))
        scale = max(num / den, 1e-6) if den > 0 else 1.0
    rms = np.array([c * ms[0] - s_ * ms[1], s_ * ms[0] + c * ms[1]])
    t = np.zeros(3)
    t[:2] = md - scale * rms
    return float(scale), theta, t


def _icp(
    q0: np.ndarray,
    positions: np.ndarray,
    faces: np.ndarray,
    samples: np.ndarray,
    init: Similarity,
    *,
    fix_scale: float | None,
    iterations: int,
) -> Similarity:
    sim = init
    prev = np.inf
    for _ in range(iterations):  # ICP iterations; each is vectorised
        q = sim.apply(q0)
        proj = closest_points(q, positions, faces)
        d_rt, nn = cKDTree(q).query(samples)
        chamfer = 0.5 * (float(np.sqrt(proj.sqdist).mean()) + float(d_rt.mean()))
        sim = Similarity(sim.scale, sim.yaw, sim.translation, chamfer)
        if chamfer > prev * (1.0 - 1e-4):
            break
        prev = chamfer
        src = np.vstack([q0, q0[nn]])
        dst = np.vstack([proj.points, samples])
        s, th, t = upright_similarity_fit(src, dst, scale=fix_scale)
        sim = Similarity(s, th, t, chamfer)
    return sim


def align_target(
    target: np.ndarray,
    positions: np.ndarray,
    faces: np.ndarray,
    *,
    fix_scale: float | None = None,
    n_coarse: int = 400,
    coarse_iterations: int = 10,
    iterations: int = 30,
) -> tuple[np.ndarray, Similarity]:
    """Upright similarity ICP of a target onto the robot's outer surface.

    Parameters
    ----------
    target : ndarray, shape (k, 3)
        Target points in any pose (typically after :func:`~larkit.morphing.targets.place_target`).
    positions : ndarray, shape (n, 3)
        Robot configuration.
    faces : ndarray, shape (f, 3)
        Outer mesh.
    fix_scale : float, optional
        Keep the target's size fixed, multiplied by this factor (1: as given).
    n_coarse : int
        Target points used to compare the starting yaws.
    coarse_iterations : int
        ICP iterations per start on those points.
    iterations : int
        ICP iterations of the final refinement on all points.

    Returns
    -------
    placed : ndarray, shape (k, 3)
    similarity : Similarity
        Maps the target, lowered to rest on ``z = 0``, to ``placed``.
    """
    q = np.array(target, dtype=np.float64)
    q[:, 2] -= q[:, 2].min()  # rest on the ground; the fit keeps it there (t_z = 0, Rz keeps z)
    samples = surface_samples(positions, faces, _ROBOT_SAMPLES)
    coarse_idx = np.linspace(0, len(q) - 1, min(n_coarse, len(q))).astype(np.int64)
    qc = q[coarse_idx]

    # starting yaws: multiples of 45 degrees and the principal-axis alignment (both signs)
    def axis_angle(p: np.ndarray) -> float:
        xy = p[:, :2] - p[:, :2].mean(axis=0)
        _, v = np.linalg.eigh(xy.T @ xy)
        return float(np.arctan2(v[1, -1], v[0, -1]))

    delta = axis_angle(samples) - axis_angle(q)
    yaws = [k * np.pi / 4 for k in range(8)] + [delta, delta + np.pi]
    base = q
    s0 = 1.0 if fix_scale is None else float(fix_scale)
    best: Similarity | None = None
    for yaw in yaws:  # a handful of starts
        c, s_ = np.cos(yaw), np.sin(yaw)
        rc = np.column_stack([c * base[:, 0] - s_ * base[:, 1], s_ * base[:, 0] + c * base[:, 1]]) * s0
        t = np.zeros(3)
        t[:2] = samples[:, :2].mean(axis=0) - rc.mean(axis=0)
        init = Similarity(s0, yaw, t, np.inf)
        sim = _icp(qc, positions, faces, samples, init, fix_scale=fix_scale, iterations=coarse_iterations)
        if best is None or sim.chamfer < best.chamfer:
            best = sim
    assert best is not None
    best = _icp(q, positions, faces, samples, best, fix_scale=fix_scale, iterations=iterations)
    return best.apply(q), best
