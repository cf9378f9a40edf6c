"""Certify the straight-line motion between two configurations (between-steps feasibility).

The paper checks constraints only at the end points of a step. :func:`certify_step` is
the step's between-steps part: it certifies the motion with the step's own certifier
(:func:`certify_segment`, ``StepOptions.certify="own"``) or the stand-alone
:func:`larkit.constraints.sweep.certify_motion` (``"sweep"``), and turns a failure into
cuts at the failing points or a shortened step. Both certifiers bound with the one
Lipschitz bisection of :mod:`larkit.constraints.bisection`. :func:`certify_segment`:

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

* joint angles (when ``min_angle > 0``): the angle between the actuators ``u(t)``,
  ``w(t)`` of a joint changes at rate at most ``|du|/min|u| + |dw|/min|w|`` (the exact
  smallest lengths along the motion, as above), bisected like clearance; rows outside the
  candidate set are certified when ``within`` exceeds the largest such change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import kernels
from ..constraints import ConstraintKind, ConstraintOptions, ConstraintSet, evaluate_constraints, segment_distance
from ..constraints.bisection import lipschitz_bisect
from ..constraints.obstacles import Obstacle, segment_values
from ..constraints.subset import evaluate_subset
from ..errors import InputError
from ..model import Robot
from ..terrain import FlatGround, Slope, Terrain
from ..tolerances import TOL
from .cuts import Candidates, Cuts, sub_rows, take_rows

__all__ = [
    "SegmentCertificate",
    "Verdict",
    "certify_segment",
    "certify_step",
    "end_rate_excess",
    "motion_bounds",
    "sweep_certifier",
]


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
    if kernels.enabled():
        from ..kernels import _certify

        lipk = 0.0 if terrain is None else float(terrain.lipschitz)
        rel_k, ground_k = _certify.motion_bounds(np.ascontiguousarray(d, dtype=np.float64), lipk)
        return float(rel_k), float(ground_k)
    c = 0.5 * (d.max(axis=0) + d.min(axis=0))  # centre of the displacements' bounding box
    rel = 2.0 * float(np.max(np.linalg.norm(d - c, axis=1), initial=0.0))
    lip = 0.0 if terrain is None else float(terrain.lipschitz)
    ground = float(np.max(np.abs(d[:, 2]) + lip * np.linalg.norm(d[:, :2], axis=1), initial=0.0))
    return rel, ground


def _linear_terrain(terrain: Terrain | None) -> bool:
    return terrain is None or isinstance(terrain, FlatGround | Slope)


def _lipschitz_min(g_of_t, lips: np.ndarray, g0: np.ndarray, g1: np.ndarray, max_depth: int):
    """Certified lower bound on ``min_t g`` for each row and where its smallest sample lies.

    The shared bisection (:func:`~larkit.constraints.bisection.lipschitz_bisect`) proving
    ``g >= 0``, every interval refined (no pruning after a violation) so that the smallest
    sample, where a cut is placed, is found. Returns ``(bound (k,), t_of_smallest_sample (k,))``.
    """
    r = lipschitz_bisect(g_of_t, lips, g0, g1, np.zeros(g0.shape[0]), max_depth, prune=False)
    return r.bound, r.t_min


def _g_clear_numpy(p0, ea, eb, va, vb, r: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Distance (m) of the actuator pairs ``r`` (rows of ``ea``, ``eb``) at ``p0 + t dp``:
    the numpy reference of the certification's clearance samples."""
    tt = t[:, None]
    P0, P1 = p0[ea[r, 0]] + tt * va[r, 0], p0[ea[r, 1]] + tt * va[r, 1]
    Q0, Q1 = p0[eb[r, 0]] + tt * vb[r, 0], p0[eb[r, 1]] + tt * vb[r, 1]
    return segment_distance(P0, P1, Q0, Q1).distance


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
    atol: float = TOL.step_violation,
    values1: np.ndarray | None = None,
    min_angle: float = 0.0,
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
    min_angle : float, rad
        The joint-angle bound; ``cand``'s ANGLE rows are certified when it is positive.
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
    if kernels.enabled():
        from ..kernels import _certify

        ts, Lmin, Lmax = _certify.length_extremes(
            np.ascontiguousarray(p0, dtype=np.float64),
            np.ascontiguousarray(dp, dtype=np.float64),
            np.ascontiguousarray(e, dtype=np.int64),
        )
    else:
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

    if min_angle > 0:
        uncovered |= _certify_angles(p0, dp, e, cand, Lmin, within, min_angle, max_depth, atol, minima, failing, worst)

    min_distance = float("nan")
    if clearance:
        rows = cand.of_kind(ConstraintKind.CLEARANCE)
        ea = e[cand.members[rows, 0]]
        eb = e[cand.members[rows, 1]]
        va = dp[ea]  # (k, 2, 3)
        vb = dp[eb]
        lip = np.max(np.linalg.norm(va[:, :, None, :] - vb[:, None, :, :], axis=3).reshape(-1, 4), axis=1)

        if kernels.enabled():
            from ..kernels import _segments

            p0c = np.ascontiguousarray(p0, dtype=np.float64)
            dpc = np.ascontiguousarray(dp, dtype=np.float64)
            e64 = np.ascontiguousarray(e, dtype=np.int64)
            ma = np.ascontiguousarray(cand.members[rows, 0], dtype=np.int64)
            mb = np.ascontiguousarray(cand.members[rows, 1], dtype=np.int64)

            def g_clear(r: np.ndarray, t: np.ndarray) -> np.ndarray:
                tt = np.ascontiguousarray(t, dtype=np.float64)
                return _segments.moving_pair_distance(p0c, dpc, e64, ma[r], mb[r], tt)[0] - lim.diameter

        else:

            def g_clear(r: np.ndarray, t: np.ndarray) -> np.ndarray:
                return _g_clear_numpy(p0, ea, eb, va, vb, r, t) - lim.diameter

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


_CLASS_KIND = {
    "min_length": ConstraintKind.MIN_LENGTH,
    "max_length": ConstraintKind.MAX_LENGTH,
    "clearance": ConstraintKind.CLEARANCE,
    "ground": ConstraintKind.GROUND,
    "angle": ConstraintKind.ANGLE,
    "obstacle": ConstraintKind.OBSTACLE,
}


def sweep_certifier(mode: str):
    """:func:`larkit.constraints.sweep.certify_motion` for ``certify`` mode ``"sweep"`` or
    ``"auto"`` when importable, else ``None`` (the step's own certifier).

    Raises
    ------
    InputError
        ``"sweep"`` asked for and not importable.
    """
    if mode not in ("auto", "sweep"):
        return None
    try:
        from ..constraints.sweep import certify_motion
    except ImportError:
        if mode == "sweep":
            raise InputError("StepOptions.certify='sweep': larkit.constraints.sweep is not available") from None
        return None
    return certify_motion


@dataclass(frozen=True)
class Verdict:
    """Outcome of :func:`certify_step`.

    Attributes
    ----------
    ok : bool
        The motion is certified (possibly shortened: see ``dt``).
    min_clearance : float
        Certified lower bound of the smallest distance between actuators sharing no joint
        along the motion (m); ``nan`` when not computed.
    dt : float
        The step (s), shortened to a certified prefix when the sweep certifier allows it.
    positions : ndarray (n, 3)
        The end of the (possibly shortened) step.
    failure : str
        Why the motion was not certified (empty when ok).
    """

    ok: bool
    min_clearance: float
    dt: float
    positions: np.ndarray
    failure: str = ""


def certify_step(
    robot: Robot,
    pos: np.ndarray,
    x_dot: np.ndarray,
    dt: float,
    cand: Candidates,
    cuts: Cuts,
    constraints: ConstraintOptions,
    certifier,
    g_cand: np.ndarray | None,
    messages: list[str],
) -> Verdict:
    """Certify the straight-line motion ``pos -> pos + dt x_dot``; on failure add cuts.

    A constraint that fails at ``t`` along the motion is cut at ``y = pos + t dt x_dot``,
    asked at the fraction ``max(t, 1e-3)`` of the step.

    Parameters
    ----------
    robot : Robot
    pos : ndarray (n, 3), metres
    x_dot : ndarray (3n,), m/s
    dt : float, s
    cand : Candidates
        The step's candidate set (widened here when the motion outgrows it).
    cuts : Cuts
        The step's cuts (appended to).
    constraints : ConstraintOptions
    certifier : callable or None
        :func:`larkit.constraints.sweep.certify_motion`, or ``None`` for :func:`certify_segment`
        (used also when there are obstacles, which ``certify_motion`` does not certify).
    g_cand : ndarray or None
        The candidates' values at the end (saves two evaluations), ``None`` if not known.
    messages : list of str
        Notes for ``StepResult.message`` (appended to).
    """
    n = pos.shape[0]
    margin = cand.margin
    terrain = constraints.terrain
    p_new = pos + dt * x_dot.reshape(n, 3)
    cs = cand.cs
    assert cs is not None
    if certifier is not None and constraints.obstacles:
        # certify_motion has no obstacle class: it would pass a motion through an obstacle.
        certifier = None
    if certifier is not None:
        res = certifier(robot, pos, p_new, constraints)
        min_clear = float(res.min_clearance) + robot.limits.diameter if np.isfinite(res.min_clearance) else np.nan
        if res.ok:
            return Verdict(True, min_clear, dt, p_new)
        added = False
        for cb in res.classes.values():
            kind = _CLASS_KIND.get(cb.name)
            if cb.certified or kind is None or kind is ConstraintKind.ANGLE:
                continue
            mem = np.asarray(cb.members, dtype=np.int64)
            hit = np.flatnonzero((cs.kind == int(kind)) & np.all(cs.members[:, : mem.size] == mem, axis=1))
            if hit.size:
                t = float(cb.t)
                y = pos + t * dt * x_dot.reshape(n, 3)
                gi, Ji = evaluate_subset(robot, sub_rows(cs, hit[:1]), y, terrain, constraints.obstacles)
                cuts.add_at(Ji, gi, y, margin, max(t, 1e-3), [cs.describe(int(hit[0]))])
                added = True
        if not added and res.t_safe > 0.1:
            # [0, t_safe] is certified: take the shortened step.
            dt *= 0.99 * float(res.t_safe)
            messages.append(f"step shortened to the certified part of the motion ({res.t_safe:.3f})")
            return Verdict(True, min_clear, dt, pos + dt * x_dot.reshape(n, 3))
        failure = "motion between steps not certified: " + "; ".join(res.failures[:3])
        return Verdict(False, min_clear, dt, p_new, failure)
    cert = certify_segment(
        robot,
        pos,
        p_new,
        cs,
        within=cand.W,
        terrain=terrain,
        ground=constraints.ground,
        clearance=constraints.clearance,
        values1=g_cand,
        min_angle=robot.limits.min_angle if constraints.min_angle is None else float(constraints.min_angle),
        obstacles=constraints.obstacles,
    )
    if cert.ok:
        return Verdict(True, cert.min_distance, dt, p_new)
    # Take the failing rows out of the current candidate set before it may be widened:
    # their indices refer to it, not to the rebuilt one.
    failing = [
        (sub_rows(cs, np.array([i])), cs.describe(int(i)), float(t))
        for i, t in zip(cert.failing, cert.worst_t, strict=True)
    ]
    if cert.uncovered:
        cand.evaluate(2 * cand.W)
    for sub, label, t in failing:
        y = pos + t * dt * x_dot.reshape(n, 3)
        if sub.kind[0] == int(ConstraintKind.ANGLE):  # not in evaluate_subset: the full layer at y
            cs_y = evaluate_constraints(robot, y, constraints, within=cand.W)
            hit = np.flatnonzero((cs_y.kind == sub.kind[0]) & np.all(cs_y.members == sub.members[0], axis=1))
            if hit.size:
                cuts.add_at(take_rows(cs_y.jacobian, hit[:1]), cs_y.values[hit[:1]], y, margin, max(t, 1e-3), [label])
            continue
        gi, Ji = evaluate_subset(robot, sub, y, terrain, constraints.obstacles)
        cuts.add_at(Ji, gi, y, margin, max(t, 1e-3), [label])
    return Verdict(False, cert.min_distance, dt, p_new, "motion between steps not certified")


def _angle(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Angles (rad) between rows of ``u`` and ``w``, by atan2 (accurate near 0 and pi)."""
    cross = np.linalg.norm(np.cross(u, w), axis=1)
    return np.arctan2(cross, np.einsum("ij,ij->i", u, w))


def _certify_angles(
    p0: np.ndarray,
    dp: np.ndarray,
    e: np.ndarray,
    cand: ConstraintSet,
    Lmin: np.ndarray,
    within: float,
    min_angle: float,
    max_depth: int,
    atol: float,
    minima: dict,
    failing: list[np.ndarray],
    worst: list[np.ndarray],
) -> bool:
    """Joint angles along the motion (module notes); returns whether rows outside ``cand`` are uncovered."""
    b = dp[e[:, 0]] - dp[e[:, 1]]
    with np.errstate(divide="ignore"):
        turn = np.where(Lmin > 0, np.linalg.norm(b, axis=1) / Lmin, np.inf)  # |d(unit vector)/dt| bound
    outside = within - 2.0 * float(np.max(turn, initial=0.0))
    rows = cand.of_kind(ConstraintKind.ANGLE)
    v, ka, kb = cand.members[rows, 0], cand.members[rows, 1], cand.members[rows, 2]
    oa = np.where(e[ka, 0] == v, e[ka, 1], e[ka, 0])
    ob = np.where(e[kb, 0] == v, e[kb, 1], e[kb, 0])
    u0, du = p0[oa] - p0[v], dp[oa] - dp[v]
    w0, dw = p0[ob] - p0[v], dp[ob] - dp[v]
    lip = turn[ka] + turn[kb]

    def g_angle(r: np.ndarray, t: np.ndarray) -> np.ndarray:
        tt = t[:, None]
        return _angle(u0[r] + tt * du[r], w0[r] + tt * dw[r]) - min_angle

    kk = np.arange(rows.size)
    lbd, tw = _lipschitz_min(g_angle, lip, g_angle(kk, np.zeros(rows.size)), g_angle(kk, np.ones(rows.size)), max_depth)
    minima[ConstraintKind.ANGLE] = float(min(np.min(lbd, initial=np.inf), outside))
    bad = lbd < -atol
    failing.append(rows[bad])
    worst.append(tw[bad])
    return outside < 0


def end_rate_excess(
    p0: np.ndarray, p1: np.ndarray, edges: np.ndarray, vmax: float, dt: float, rtol: float = 1e-9
) -> tuple[np.ndarray, np.ndarray] | None:
    r"""Rate rows ``[R; -R]`` whose actuator exceeds ``vmax`` at the END of the straight step.

    The QP bounds ``|R x_dot|``: the rate at the start of the straight-line motion. Along
    it, ``dL/ds = d(s).D/|d(s)|`` is monotone in the angle between ``d(s)`` and ``D``, so
    the largest rate is at an end; at ``s = 1`` it is ``(|d_1| - d_0 . d_1/|d_1|) / dt``,
    larger than at the start by about ``dt |v_perp|^2 / L`` (40 % next to a roll in the
    paper's S, before this check). The driver tightens those rows by their excess and
    solves again, until every end rate is within ``vmax (1 + rtol)``.

    Returns
    -------
    (rows, excess) or None
        Row indices into ``[R; -R]`` (``k`` lengthening, ``m + k`` shortening) and the
        excess of each (m/s); ``None`` when there is none.
    """
    d0 = p0[edges[:, 0]] - p0[edges[:, 1]]
    d1 = p1[edges[:, 0]] - p1[edges[:, 1]]
    n1 = np.linalg.norm(d1, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = (n1 - np.einsum("ij,ij->i", d0, d1) / n1) / dt  # signed rate at the end, m/s
    rate = np.nan_to_num(rate, nan=0.0)
    bad = np.flatnonzero(np.abs(rate) > vmax * (1.0 + rtol))
    if bad.size == 0:
        return None
    m = edges.shape[0]
    rows = np.where(rate[bad] > 0, bad, m + bad)
    return rows, np.abs(rate[bad]) - vmax
