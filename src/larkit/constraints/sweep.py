"""Feasibility between steps: certify the straight-line motion ``x(t) = x0 + t (x1 - x0)``.

The paper checks constraints only at the end of each step and says so (section IV-B).
:func:`certify_motion` proves, or refutes, that every constraint holds for all
``t in [0, 1]``:

* lengths, exactly: each squared length ``|d0 + t dd|^2`` is a convex quadratic in ``t``;
  its minimum over ``[0, 1]`` is at ``t* = clip(-d0.dd / dd.dd)`` and its maximum at an
  end point;
* flat or sloped ground, exactly: ``z - h(x, y)`` is linear in ``t``;
* other terrains, clearance and joint angles, by a certified Lipschitz bound refined
  adaptively: if ``|g'(t)| <= l`` then on ``[t0, t1]`` ``g >= (g(t0) + g(t1) - l (t1 - t0)) / 2``.
  Intervals whose bound does not prove ``g >= -atol`` are bisected (vectorised over all
  intervals) until it does, until a sample shows a violation, or until ``max_depth``.
  Lipschitz constants: clearance ``l = max_{i in a, j in b} |v_i - v_j|`` (every point of a
  segment moves by a convex combination of its end points' displacements ``v``); terrain
  ``l = |v_z| + Lip(h) |v_xy|``; angle ``l = |v_u| / min|u(t)| + |v_w| / min|w(t)|``
  (the direction of ``u(t)`` turns at most at rate ``|u'| / |u|``);
* pairs of actuators farther apart at ``t = 0`` than ``diameter + 2 D + clearance_within``,
  where ``D = max_i |v_i - c|`` is the largest vertex displacement relative to a common
  translation ``c``, cannot come within ``diameter`` (relative to ``c`` each segment point
  moves at most ``D``, and a common translation changes no distance): only the broad
  phase's candidates at that threshold are refined.

The bound reported for each class is a certified lower bound of the minimum of ``g`` over
the motion (the value of a sample when a violation is found, an upper bound of the true
minimum that proves it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..model import Robot, check_positions
from ..terrain import FlatGround, Slope, Terrain
from ..tolerances import TOL
from ._core import ConstraintOptions
from .angles import _cached_incident_pairs
from .bisection import Bisection, lipschitz_bisect
from .broadphase import candidate_pairs
from .segments import segment_distance

__all__ = ["ClassBound", "MotionCertificate", "certify_motion"]


@dataclass(frozen=True)
class ClassBound:
    """The minimum of one constraint class along the motion.

    Attributes
    ----------
    name : str
        ``min_length``, ``max_length``, ``clearance``, ``ground`` or ``angle``.
    lower_bound : float
        Certified lower bound of ``min_t g`` (m; rad for angle). When a violation was
        found: the violating sample's value.
    t : float
        Where the smallest sampled (or exact) value lies.
    members : tuple of int
        Actuator(s), vertex, or (vertex, actuator, actuator) of the worst constraint.
    certified : bool
        Every constraint of the class was proven ``>= -atol`` (``>= min(g(0), 0) - atol``
        with ``relative_to_start``) along the whole motion.
    """

    name: str
    lower_bound: float
    t: float
    members: tuple[int, ...]
    certified: bool


@dataclass(frozen=True)
class MotionCertificate:
    """Outcome of :func:`certify_motion`.

    Attributes
    ----------
    ok : bool
        Every constraint is proven ``>= -atol`` (or not worse than at the start, see
        ``relative_to_start``) on the whole motion.
    classes : dict of str to ClassBound
    t_safe : float
        ``[0, t_safe]`` is certified (1.0 when ``ok``): a step shortened by this factor
        is feasible throughout.
    failures : list of str
        One line per constraint violated (or not certified) along the motion.
    n_candidates : int
        Actuator pairs refined exactly.
    """

    ok: bool
    classes: dict[str, ClassBound]
    t_safe: float
    failures: list[str] = field(default_factory=list)
    n_candidates: int = 0

    @property
    def min_clearance(self) -> float:
        """Certified lower bound of ``distance - diameter`` over the motion (m); inf without clearance."""
        c = self.classes.get("clearance")
        return np.inf if c is None else c.lower_bound

    @property
    def worst(self) -> ClassBound:
        """The class with the smallest bound."""
        return min(self.classes.values(), key=lambda c: c.lower_bound)


def _refine(g, lip, g0, g1, floor, resolution, max_depth) -> Bisection:
    """:func:`~larkit.constraints.bisection.lipschitz_bisect` with this certifier's report: a
    violated or uncertified item reports its smallest sample (an upper bound of its minimum
    that shows the violation), the others their certified bound."""
    r = lipschitz_bisect(g, lip, g0, g1, floor, max_depth, resolution=resolution)
    r.bound = np.where(r.violated | r.uncertified, r.best, r.bound)
    return r


def _floor(g0: np.ndarray, atol: float, relative: bool) -> np.ndarray:
    """Smallest acceptable ``g`` along the motion: ``-atol``, or ``min(g0, 0) - atol``
    relative to the start (a violated constraint may not get worse)."""
    return (np.minimum(g0, 0.0) if relative else np.zeros_like(g0)) - atol


def _length_bounds(P0: np.ndarray, V: np.ndarray, edges: np.ndarray, lo: float, hi: float, atol: float, relative: bool):
    """Exact minimum of ``L - lo`` and ``hi - L`` along the motion, their ``t``, floors and
    the first ``t`` where each reaches halfway between its floor and the tolerance."""
    d0 = P0[edges[:, 0]] - P0[edges[:, 1]]
    dd = V[edges[:, 0]] - V[edges[:, 1]]
    a = np.einsum("ij,ij->i", dd, dd)
    b = np.einsum("ij,ij->i", d0, dd)
    c = np.einsum("ij,ij->i", d0, d0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ts = np.where(a > 0, np.clip(-b / np.where(a > 0, a, 1.0), 0.0, 1.0), 0.0)
    Lmin = np.linalg.norm(d0 + ts[:, None] * dd, axis=1)
    L0, L1 = np.sqrt(c), np.linalg.norm(d0 + dd, axis=1)
    tmax = np.where(L1 > L0, 1.0, 0.0)
    Lmax = np.maximum(L0, L1)

    def first_cross(bound: np.ndarray, inside_at_0: np.ndarray, larger_root: bool) -> np.ndarray:
        # roots of a t^2 + 2 b t + c - bound^2 = 0; 0 if already outside at t = 0
        disc = np.maximum(b * b - a * (c - bound * bound), 0.0)
        sgn = 1.0 if larger_root else -1.0
        with np.errstate(invalid="ignore", divide="ignore"):
            root = np.where(a > 0, (-b + sgn * np.sqrt(disc)) / np.where(a > 0, a, 1.0), 0.0)
        return np.where(inside_at_0, np.clip(root, 0.0, 1.0), 0.0)

    # t_safe: where g first reaches floor + atol/2 (inside the tolerance, room for round-off)
    f_lo, f_hi = _floor(L0 - lo, atol, relative), _floor(hi - L0, atol, relative)
    b_lo = np.maximum(lo + f_lo + 0.5 * atol, 0.0)  # L where g = floor + atol/2
    b_hi = hi - f_hi - 0.5 * atol
    bad_lo = first_cross(b_lo, L0 >= b_lo, larger_root=False)
    bad_hi = first_cross(b_hi, L0 <= b_hi, larger_root=True)
    return (Lmin - lo, ts, f_lo, bad_lo), (hi - Lmax, tmax, f_hi, bad_hi)


def _class(name: str, values: np.ndarray, ts: np.ndarray, members: np.ndarray, ok: np.ndarray) -> ClassBound:
    if values.size == 0:
        return ClassBound(name, np.inf, 0.0, (), True)
    i = int(np.argmin(values))
    return ClassBound(name, float(values[i]), float(ts[i]), tuple(int(v) for v in members[i]), bool(ok.all()))


def certify_motion(
    robot: Robot,
    positions0: np.ndarray,
    positions1: np.ndarray,
    options: ConstraintOptions = ConstraintOptions(),  # noqa: B008 (frozen)
    *,
    atol: float = TOL.feasibility_atol,
    resolution: float = 1e-4,
    clearance_within: float = 0.05,
    max_depth: int = 24,
    relative_to_start: bool = False,
) -> MotionCertificate:
    """Certify every constraint along ``x(t) = x0 + t (x1 - x0)``, ``t in [0, 1]``.

    Parameters
    ----------
    robot : Robot
    positions0, positions1 : array_like (n, 3), metres
    options : ConstraintOptions
        The same options as :func:`~larkit.constraints.evaluate_constraints`.
    atol : float
        ``g >= -atol`` counts as satisfied (m or rad).
    resolution : float
        The bound of the class minimum is refined to within this of the smallest sample.
    clearance_within : float, metres
        Pairs farther than ``diameter + 2 D + clearance_within`` at ``t = 0`` are
        certified by the displacement bound alone (their bound is ``clearance_within``).
    max_depth : int
        Most bisections of one interval (``2^-24`` of the step by default).
    relative_to_start : bool
        Accept ``g(t) >= min(g(0), 0) - atol`` instead of ``g(t) >= -atol``: a constraint
        already violated at the start may not get worse (a step that restores it is
        certified), the others must hold as usual.

    Returns
    -------
    MotionCertificate

    Raises
    ------
    InputError
        Positions of the wrong shape or not finite, or bad parameters.
    """
    P0 = check_positions(positions0, "positions0")
    P1 = check_positions(positions1, "positions1")
    n = robot.n_vertices
    if P0.shape[0] != n or P1.shape[0] != n:
        raise InputError(f"positions0/positions1: expected {n} vertices, got {P0.shape[0]} and {P1.shape[0]}")
    if not (atol >= 0 and resolution > 0 and clearance_within >= 0 and max_depth >= 0):
        raise InputError("certify_motion: atol, clearance_within must be >= 0, resolution > 0, max_depth >= 0")
    if options.terrain is not None and not isinstance(options.terrain, Terrain):
        raise InputError(f"options.terrain: expected a larkit.terrain.Terrain, got {type(options.terrain).__name__}")
    lim, edges = robot.limits, robot.edges
    V = P1 - P0
    classes: dict[str, ClassBound] = {}
    failures: list[str] = []
    t_safe = 1.0
    edge_members = np.arange(robot.n_edges)[:, None]

    def record(name: str, values, ts, members, bad, violated, uncertified, describe) -> None:
        nonlocal t_safe
        classes[name] = _class(name, values, ts, members, ~(violated | uncertified))
        for i in np.flatnonzero(violated | uncertified):
            what = "violated" if violated[i] else "not certified"
            who = describe(tuple(int(v) for v in members[i]))
            failures.append(f"{name} {who}: {what}, g = {values[i]:.3g} near t = {ts[i]:.3g}")
        if np.any(violated | uncertified):
            t_safe = min(t_safe, float(np.min(bad[violated | uncertified])))

    def edge_name(k: int) -> str:
        return f"{k} ({edges[k, 0]}-{edges[k, 1]})"

    lengths = _length_bounds(P0, V, edges, lim.min_length, lim.max_length, atol, relative_to_start)
    for name, (g, ts, fl, bad) in zip(("min_length", "max_length"), lengths, strict=True):
        record(name, g, ts, edge_members, bad, g < fl, np.zeros_like(g, bool), lambda m: f"actuator {edge_name(m[0])}")

    if options.ground:
        terrain = options.terrain
        z0 = P0[:, 2] - (0.0 if terrain is None else terrain.height(P0[:, :2]))
        z1 = P1[:, 2] - (0.0 if terrain is None else terrain.height(P1[:, :2]))
        verts = np.arange(n)[:, None]
        if terrain is None or isinstance(terrain, (FlatGround, Slope)):  # linear in t: exact
            gmin = np.minimum(z0, z1)
            ts = np.where(z0 <= z1, 0.0, 1.0)
            fl = _floor(z0, atol, relative_to_start)
            with np.errstate(invalid="ignore", divide="ignore"):
                level = z0 - (fl + 0.5 * atol)  # how far g may fall before reaching floor + atol/2
                bad = np.where(level < 0, 0.0, np.clip(level / np.where(z0 > z1, z0 - z1, 1.0), 0.0, 1.0))
            record("ground", gmin, ts, verts, bad, gmin < fl, np.zeros(n, bool), lambda m: f"vertex {m[0]}")
        else:
            lip = np.abs(V[:, 2]) + terrain.lipschitz * np.linalg.norm(V[:, :2], axis=1)

            def g_ground(i: np.ndarray, t: np.ndarray) -> np.ndarray:
                p = P0[i] + t[:, None] * V[i]
                return p[:, 2] - terrain.height(p[:, :2])

            r = _refine(g_ground, lip, z0, z1, _floor(z0, atol, relative_to_start), resolution, max_depth)
            record("ground", r.bound, r.t_min, verts, r.t_bad, r.violated, r.uncertified, lambda m: f"vertex {m[0]}")

    n_cand = 0
    if options.clearance:
        # Distances depend on relative motion only: discount a common translation c (any c
        # is valid; the centre of the displacements' bounding box keeps D small).
        c = 0.5 * (V.min(axis=0) + V.max(axis=0))
        D = float(np.max(np.linalg.norm(V - c, axis=1)))
        pairs = candidate_pairs(P0, edges, lim.diameter + 2 * D + clearance_within)
        n_cand = int(pairs.shape[0])
        ends = np.concatenate([edges[pairs[:, 0]], edges[pairs[:, 1]]], axis=1)  # (k, 4) vertices

        def g_clear(i: np.ndarray, t: np.ndarray) -> np.ndarray:
            e = ends[i]
            pts = [np.take(P0, e[:, j], axis=0) + t[:, None] * np.take(V, e[:, j], axis=0) for j in range(4)]
            return segment_distance(*pts).distance - lim.diameter

        Ve = V[ends]  # (k, 4, 3)
        rel = Ve[:, :2, None, :] - Ve[:, None, 2:, :]
        lip = np.linalg.norm(rel, axis=3).reshape(-1, 4).max(axis=1) if n_cand else np.zeros(0)
        k = np.arange(n_cand)
        c0 = g_clear(k, np.zeros(n_cand))
        r = _refine(
            g_clear, lip, c0, g_clear(k, np.ones(n_cand)), _floor(c0, atol, relative_to_start), resolution, max_depth
        )
        far = np.array([[clearance_within]])
        values = np.concatenate([r.bound, far[0]])
        record(
            "clearance",
            values,
            np.concatenate([r.t_min, [0.0]]),
            np.concatenate([pairs, [[-1, -1]]]),
            np.concatenate([r.t_bad, [np.inf]]),
            np.concatenate([r.violated, [False]]),
            np.concatenate([r.uncertified, [False]]),
            lambda m: f"actuators {edge_name(m[0])} and {edge_name(m[1])}" if m[0] >= 0 else "far pairs",
        )

    min_angle = lim.min_angle if options.min_angle is None else float(options.min_angle)
    if min_angle > 0:
        tri = _cached_incident_pairs(edges)
        v = tri[:, 0]
        oa = np.where(edges[tri[:, 1], 0] == v, edges[tri[:, 1], 1], edges[tri[:, 1], 0])
        ob = np.where(edges[tri[:, 2], 0] == v, edges[tri[:, 2], 1], edges[tri[:, 2], 0])

        def min_norm(u0: np.ndarray, du: np.ndarray) -> np.ndarray:  # min over t in [0,1] of |u0 + t du|
            a = np.einsum("ij,ij->i", du, du)
            with np.errstate(invalid="ignore", divide="ignore"):
                ts = np.where(a > 0, np.clip(-np.einsum("ij,ij->i", u0, du) / np.where(a > 0, a, 1.0), 0, 1), 0.0)
            return np.linalg.norm(u0 + ts[:, None] * du, axis=1)

        du, dw = V[oa] - V[v], V[ob] - V[v]
        mu, mw = min_norm(P0[oa] - P0[v], du), min_norm(P0[ob] - P0[v], dw)
        with np.errstate(invalid="ignore", divide="ignore"):
            lip = np.linalg.norm(du, axis=1) / mu + np.linalg.norm(dw, axis=1) / mw
        lip = np.where(np.isfinite(lip), lip, 1e300)  # a zero-length actuator: only samples decide

        def g_angle(i: np.ndarray, t: np.ndarray) -> np.ndarray:
            return _angles_at(P0, V, tri[i], oa[i], ob[i], t) - min_angle

        kk = np.arange(tri.shape[0])
        a0 = g_angle(kk, np.zeros(len(kk)))
        r = _refine(
            g_angle, lip, a0, g_angle(kk, np.ones(len(kk))), _floor(a0, atol, relative_to_start), resolution, max_depth
        )
        record(
            "angle",
            r.bound,
            r.t_min,
            tri,
            r.t_bad,
            r.violated,
            r.uncertified,
            lambda m: f"at vertex {m[0]} between actuators {edge_name(m[1])} and {edge_name(m[2])}",
        )

    ok = not failures
    return MotionCertificate(ok, classes, 1.0 if ok else t_safe, failures, n_cand)


def _angles_at(
    P0: np.ndarray, V: np.ndarray, tri: np.ndarray, oa: np.ndarray, ob: np.ndarray, t: np.ndarray
) -> np.ndarray:
    v = tri[:, 0]
    pv = P0[v] + t[:, None] * V[v]
    u = P0[oa] + t[:, None] * V[oa] - pv
    w = P0[ob] + t[:, None] * V[ob] - pv
    return np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w))
