"""Certify the straight-line motion between two configurations (between-steps feasibility).

The paper checks constraints only at the end points of a step. This module is the motion
step's own certifier, used until (or instead of) ``larkit.constraints.sweep``:

* lengths: along ``p(t) = p0 + t (p1 - p0)`` each squared length is a convex quadratic in
  ``t``, so its minimum over ``[0, 1]`` is exact in closed form and its maximum is at an
  end point: exact for every actuator;
* ground: flat and sloped terrain are linear in ``t``: the end points are exact; other
  terrains use the clearance bound below with ``|d/dt (z - h)| <= |dz| + Lip(h) |dxy|``;
* clearance: the distance between two moving segments changes at rate at most
  ``max_{i in a, j in b} |dp_i - dp_j|`` (the largest relative speed of their end points),
  so on ``[t0, t1]`` it is at least ``(d(t0) + d(t1) - l (t1 - t0)) / 2``; intervals whose
  bound is below zero are bisected (adaptive, vectorised) up to ``max_depth`` times:
  conservative, never optimistic;
* obstacles: the distance from a moving segment to a fixed convex solid changes at rate
  at most the larger speed of its two end points: the same bisection;
* constraints not in the candidate set had ``g >= within`` at the start and move at most
  ``motion_bound`` (metres): certified when ``within > motion_bound``.

ANGLE rows are checked at the end points only (documented limitation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constraints import ConstraintKind, ConstraintSet, segment_distance
from ..constraints.obstacles import Obstacle, segment_values
from ..model import Robot
from ..terrain import FlatGround, Slope, Terrain

__all__ = ["SegmentCertificate", "certify_segment", "motion_bounds"]


@dataclass(frozen=True)
class SegmentCertificate:
    """Outcome of :func:`certify_segment`.

    Attributes
    ----------
    ok : bool
    minima : dict ConstraintKind -> float
        Certified lower bound of each class's smallest value along the motion.
    failing : ndarray of int
        Rows of the candidate set that could not be certified >= 0.
    worst_t : ndarray (len(failing),)
        Parameter in ``[0, 1]`` of the smallest sampled value of each failing row.
    uncovered : bool
        The bound for constraints outside the candidate set failed (widen ``within``).
    min_distance : float
        Certified lower bound of the smallest distance between actuators sharing no joint
        (metres; ``nan`` when clearance is not checked).
    """

    ok: bool
    minima: dict
    failing: np.ndarray
    worst_t: np.ndarray
    uncovered: bool
    min_distance: float


def motion_bounds(p0: np.ndarray, p1: np.ndarray, terrain: Terrain | None) -> tuple[float, float]:
    """``(relative, ground)``: largest change of a length or clearance (relative motion of
    two vertices) and of a ground value over the straight motion ``p0 -> p1`` (metres)."""
    d = p1 - p0
    c = 0.5 * (d.max(axis=0) + d.min(axis=0))  # centre of the displacements' bounding box
    rel = 2.0 * float(np.max(np.linalg.norm(d - c, axis=1), initial=0.0))
    lip = 0.0 if terrain is None else float(terrain.lipschitz)
    ground = float(np.max(np.abs(d[:, 2]) + lip * np.linalg.norm(d[:, :2], axis=1), initial=0.0))
    return rel, ground


def _linear_terrain(terrain: Terrain | None) -> bool:
    return terrain is None or isinstance(terrain, FlatGround | Slope)


def _lipschitz_min(g_of_t, lips: np.ndarray, g0: np.ndarray, g1: np.ndarray, max_depth: int):
    """Certified lower bound on ``min_t g`` for each row, by bisection with Lipschitz ``lips``.

    ``g_of_t(rows, t)`` evaluates rows at parameters ``t`` (both ``(k,)``). Returns
    ``(bound (k,), t_of_smallest_sample (k,))``.
    """
    k = g0.shape[0]
    bound = np.full(k, np.inf)
    best = np.minimum(g0, g1)
    best_t = np.where(g0 <= g1, 0.0, 1.0)
    rows = np.arange(k)
    ta, tb, ga, gb = np.zeros(k), np.ones(k), g0.copy(), g1.copy()
    for depth in range(max_depth + 1):
        lb = 0.5 * (ga + gb - lips[rows] * (tb - ta))
        done = (lb >= 0) | (depth == max_depth)
        np.minimum.at(bound, rows[done], np.minimum(lb[done], np.minimum(ga[done], gb[done])))
        keep = ~done
        if not np.any(keep):
            break
        rows, ta, tb, ga, gb = rows[keep], ta[keep], tb[keep], ga[keep], gb[keep]
        tm = 0.5 * (ta + tb)
        gm = g_of_t(rows, tm)
        better = gm < best[rows]
        np.minimum.at(best, rows, gm)
        best_t[rows[better]] = tm[better]
        rows = np.concatenate([rows, rows])
        ta, tb = np.concatenate([ta, tm]), np.concatenate([tm, tb])
        ga, gb = np.concatenate([ga, gm]), np.concatenate([gm, gb])
    return np.minimum(bound, best), best_t


def certify_segment(
    robot: Robot,
    p0: np.ndarray,
    p1: np.ndarray,
    cand: ConstraintSet,
    *,
    within: float,
    terrain: Terrain | None,
    ground: bool,
    clearance: bool,
    max_depth: int = 12,
    atol: float = 1e-12,
    values1: np.ndarray | None = None,
    obstacles: tuple[Obstacle, ...] = (),
) -> SegmentCertificate:
    """Certify every constraint along ``p(t) = p0 + t (p1 - p0)``, ``t in [0, 1]``.

    Parameters
    ----------
    robot : Robot
    p0, p1 : ndarray (n, 3), metres
    cand : ConstraintSet
        Every constraint with ``g(p0) < within`` (from ``evaluate_constraints``) — only
        its CLEARANCE and GROUND rows are used; lengths are checked for all actuators.
    within : float
        The threshold ``cand`` was evaluated with.
    terrain : Terrain or None
    ground, clearance : bool
        Whether those classes are enforced.
    max_depth : int
        Largest number of bisections of a clearance interval.
    atol : float
        Values ``>= -atol`` count as satisfied (round-off of vertices held at a bound).
    values1 : ndarray (len(cand),), optional
        ``cand``'s values at ``p1`` when the caller has them (saves two evaluations).
    obstacles : tuple of Box or Cylinder
        The obstacles (their rows in ``cand`` are certified; the others by the joints' motion).
    """
    lim = robot.limits
    e = robot.edges
    dp = p1 - p0
    minima: dict = {}
    failing: list[np.ndarray] = []
    worst: list[np.ndarray] = []
    rel, gmove = motion_bounds(p0, p1, terrain)

    # Lengths, exact: |a + t b|^2 is a convex quadratic in t.
    a = p0[e[:, 0]] - p0[e[:, 1]]
    b = dp[e[:, 0]] - dp[e[:, 1]]
    bb = np.einsum("ij,ij->i", b, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = np.clip(np.where(bb > 0, -np.einsum("ij,ij->i", a, b) / bb, 0.0), 0.0, 1.0)
    Lmin = np.linalg.norm(a + ts[:, None] * b, axis=1)
    Lmax = np.maximum(np.linalg.norm(a, axis=1), np.linalg.norm(a + b, axis=1))
    minima[ConstraintKind.MIN_LENGTH] = float(np.min(Lmin - lim.min_length))
    minima[ConstraintKind.MAX_LENGTH] = float(np.min(lim.max_length - Lmax))
    rows_len = np.flatnonzero((Lmin < lim.min_length - atol) | (Lmax > lim.max_length + atol))
    # Report length failures against candidate rows where they exist (else they are uncovered).
    uncovered = False
    if rows_len.size:
        for kind, bad in (
            (ConstraintKind.MIN_LENGTH, Lmin < lim.min_length),
            (ConstraintKind.MAX_LENGTH, Lmax > lim.max_length),
        ):
            rows = cand.of_kind(kind)
            hit = rows[bad[cand.members[rows, 0]]]
            failing.append(hit)
            worst.append(ts[cand.members[hit, 0]] if kind is ConstraintKind.MIN_LENGTH else np.ones(hit.size))
            if np.count_nonzero(bad) > hit.size:
                uncovered = True

    if ground:
        if _linear_terrain(terrain):
            h0 = p0[:, 2] - (0.0 if terrain is None else terrain.height(p0[:, :2]))
            h1 = p1[:, 2] - (0.0 if terrain is None else terrain.height(p1[:, :2]))
            gmin = np.minimum(h0, h1)
            minima[ConstraintKind.GROUND] = float(np.min(gmin))
            rows = cand.of_kind(ConstraintKind.GROUND)
            bad_v = gmin < -atol
            hit = rows[bad_v[cand.members[rows, 0]]]
            failing.append(hit)
            worst.append(np.where(h0[cand.members[hit, 0]] < h1[cand.members[hit, 0]], 0.0, 1.0))
            uncovered |= np.count_nonzero(bad_v) > hit.size
        else:
            rows = cand.of_kind(ConstraintKind.GROUND)
            v = cand.members[rows, 0]
            lip = np.abs(dp[v, 2]) + terrain.lipschitz * np.linalg.norm(dp[v, :2], axis=1)  # type: ignore[union-attr]

            def g_ground(r: np.ndarray, t: np.ndarray) -> np.ndarray:
                p = p0[v[r]] + t[:, None] * dp[v[r]]
                return p[:, 2] - terrain.height(p[:, :2])  # type: ignore[union-attr]

            g0 = g_ground(np.arange(rows.size), np.zeros(rows.size))
            g1 = g_ground(np.arange(rows.size), np.ones(rows.size))
            lbd, tw = _lipschitz_min(g_ground, lip, g0, g1, max_depth)
            minima[ConstraintKind.GROUND] = float(min(np.min(lbd, initial=np.inf), within - gmove))
            bad = lbd < -atol
            failing.append(rows[bad])
            worst.append(tw[bad])
            uncovered |= within - gmove < 0

    min_distance = float("nan")
    if clearance:
        rows = cand.of_kind(ConstraintKind.CLEARANCE)
        ea = e[cand.members[rows, 0]]
        eb = e[cand.members[rows, 1]]
        va = dp[ea]  # (k, 2, 3)
        vb = dp[eb]
        lip = np.max(np.linalg.norm(va[:, :, None, :] - vb[:, None, :, :], axis=3).reshape(-1, 4), axis=1)

        def g_clear(r: np.ndarray, t: np.ndarray) -> np.ndarray:
            tt = t[:, None]
            P0, P1 = p0[ea[r, 0]] + tt * va[r, 0], p0[ea[r, 1]] + tt * va[r, 1]
            Q0, Q1 = p0[eb[r, 0]] + tt * vb[r, 0], p0[eb[r, 1]] + tt * vb[r, 1]
            return segment_distance(P0, P1, Q0, Q1).distance - lim.diameter

        kk = np.arange(rows.size)
        if values1 is None:
            g0, g1 = g_clear(kk, np.zeros(rows.size)), g_clear(kk, np.ones(rows.size))
        else:
            g0, g1 = cand.values[rows], values1[rows]
        lbd, tw = _lipschitz_min(g_clear, lip, g0, g1, max_depth)
        outside = within - rel
        cmin = float(min(np.min(lbd, initial=np.inf), outside))
        minima[ConstraintKind.CLEARANCE] = cmin
        min_distance = cmin + lim.diameter
        bad = lbd < -atol
        failing.append(rows[bad])
        worst.append(tw[bad])
        uncovered |= outside < 0
    if obstacles:
        rows = cand.of_kind(ConstraintKind.OBSTACLE)
        pairs = cand.members[rows, :2]
        speed = np.linalg.norm(dp, axis=1)
        lip = np.maximum(speed[e[pairs[:, 0], 0]], speed[e[pairs[:, 0], 1]])

        eo = e[pairs[:, 0]]

        def g_obst(r: np.ndarray, t: np.ndarray) -> np.ndarray:
            i, j = eo[r, 0], eo[r, 1]
            a = p0[i] + t[:, None] * dp[i]
            b = p0[j] + t[:, None] * dp[j]
            return segment_values(a, b, pairs[r, 1], obstacles, lim.diameter)[0]

        kk = np.arange(rows.size)
        if values1 is None:
            g0, g1 = g_obst(kk, np.zeros(rows.size)), g_obst(kk, np.ones(rows.size))
        else:
            g0, g1 = cand.values[rows], values1[rows]
        lbd, tw = _lipschitz_min(g_obst, lip, g0, g1, max_depth)
        outside = within - float(np.max(speed, initial=0.0))
        minima[ConstraintKind.OBSTACLE] = float(min(np.min(lbd, initial=np.inf), outside))
        bad = lbd < -atol
        failing.append(rows[bad])
        worst.append(tw[bad])
        uncovered |= outside < 0
    if not uncovered:
        uncovered = within - rel < 0 and bool(rows_len.size)
    f = np.concatenate(failing) if failing else np.zeros(0, np.int64)
    w = np.concatenate(worst) if worst else np.zeros(0)
    ok = f.size == 0 and not uncovered and all(v >= -atol for v in minima.values())
    return SegmentCertificate(ok, minima, f.astype(np.int64), w, bool(uncovered), min_distance)
