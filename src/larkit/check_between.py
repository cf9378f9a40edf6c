r"""The independent checker between frames: every transition of a trajectory, not only its frames.

Part of ``larkit check`` (:func:`larkit.check.check_trajectory` adds these results). Like
the frame check it shares no code with the motion step or ``larkit.constraints``: its own
closed forms, its own segment distance (``check.segment_pair_distance``) and its own
bisection. Each transition ``k -> k+1`` is one of two kinds:

* **a commanded step** (frame ``k+1`` not ``rolled``): the joints move on straight lines,
  ``p(s) = p_k + s (p_{k+1} - p_k)``, ``s`` in ``[0, 1]``, over ``time[k+1] - time[k]``.

  - ``min_length_between``: ``|d_0 + s D|`` of each actuator is minimised in closed form
    (exact; the maximum is at a frame, where the frame check sees it);
  - ``clearance_between``: the exact segment distance of each pair of actuators sharing no
    joint, bounded between samples by its rate of change (at most the largest displacement
    of one actuator's end points plus the other's, both relative to any common translation,
    which moves no distance), bisected where the bound could be below ``diameter - atol``:
    a certified lower bound, refined until it decides;
  - ``ground_between``: flat and sloped ground are linear along the line (the frames
    decide); other terrains are bisected with ``|d(z - h)/ds| <= |dz| + Lip(h) |dxy|``;
  - ``angle_between`` (``min_angle > 0``): the angle between a joint's actuators ``u(s)``,
    ``w(s)`` changes at rate at most ``|du|/min|u| + |dw|/min|w|``, bisected likewise;
  - ``rate_from_positions``: ``dL/ds = d(s).D/|d(s)| = |D| cos(phi(s))``, with ``phi``
    the angle between ``d(s)`` and ``D``, monotone in ``s`` as ``d(s)`` runs along a line
    in the direction ``D``; so the largest ``|dL/dt|`` along the step is at an end,
    exactly, and must be at most ``rate_limit``. From the positions, never from the
    ``length_rates`` the QP recorded.

* **a rigid roll** (frame ``k+1`` ``rolled``; trajectory format 2): ``roll_lengths``
  (every length unchanged, to ``atol``), ``roll_rigid`` (the best rotation fitting the two
  frames, by the Kabsch method, reproduces frame ``k+1`` to ``atol``, and is a proper
  rotation), ``roll_lands`` (a vertex above the ground in frame ``k`` is on it in frame
  ``k+1``), and ``ground_between``: each vertex's path during the rotation, a circular
  arc about the fitted axis, bisected with the rate bound ``|r_perp| (1 + Lip(h))``.
  In format 1 a rolled frame also carries a commanded step, so neither kind applies; those
  transitions are skipped and a note says how many.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .terrain import FlatGround, Slope, terrain_from_spec

__all__ = ["check_between", "lipschitz_minimum", "straight_line_rates"]

#: Largest number of bisections of one interval (2^-24 of a step: far below any tolerance).
MAX_DEPTH = 24
#: Pair-transitions per vectorised batch of the clearance pre-filter (bounds memory).
_BATCH = 400_000


def lipschitz_minimum(
    g: Callable[[np.ndarray, np.ndarray], np.ndarray], lip: np.ndarray, atol: float, max_depth: int = MAX_DEPTH
) -> tuple[np.ndarray, np.ndarray]:
    """Certified lower bounds of ``min_{s in [0,1]} g_i(s)`` for rows ``i`` with rate bound ``lip_i``.

    ``g(rows, s)`` evaluates rows at parameters (both ``(k,)``). On ``[a, b]`` with values
    ``ga``, ``gb`` the minimum is at least ``(ga + gb - lip (b - a)) / 2``; an interval
    is halved, up to ``max_depth`` times, while its bound is below ``-atol`` and more than
    ``atol`` below the row's smallest sample so far (branch and bound: the reported value
    is then within ``atol`` of the true minimum). A row with ``lip = inf`` is not halved
    (its bound is ``-inf`` unless a sample is below ``-atol``): halving 24 times would cost
    2^24 evaluations a row and certify nothing.

    Returns
    -------
    value : ndarray (k,)
        The smallest sampled value where the lower bound is certified ``>= -atol`` (then
        an upper bound of a minimum certified ``>= -atol``, not necessarily close to it)
        or a sample is itself below ``-atol`` (a violation found; then within ``atol``
        above the true minimum); elsewhere the certified lower bound (undecided within
        ``atol``: reported as the violation it may be).
    s_worst : ndarray (k,)
        Parameter of each row's smallest sample.
    """
    k = lip.shape[0]
    rows = np.arange(k)
    a, b = np.zeros(k), np.ones(k)
    ga, gb = g(rows, a), g(rows, b)
    best = np.minimum(ga, gb)
    s_best = np.where(ga <= gb, 0.0, 1.0)
    bound = np.full(k, np.inf)
    for depth in range(max_depth + 1):
        lb = np.minimum(0.5 * (ga + gb - lip[rows] * (b - a)), np.minimum(ga, gb))
        # lip = inf (an actuator through zero length) bounds nothing: halving cannot help
        done = (lb >= -atol) | (lb >= best[rows] - atol) | (depth == max_depth) | np.isneginf(lb)
        np.minimum.at(bound, rows[done], lb[done])
        if np.all(done):
            break
        keep = ~done
        rows, a, b, ga, gb = rows[keep], a[keep], b[keep], ga[keep], gb[keep]
        mid = 0.5 * (a + b)
        gm = g(rows, mid)
        lower = gm < best[rows]
        np.minimum.at(best, rows, gm)
        s_best[rows[lower]] = mid[lower]
        rows = np.concatenate([rows, rows])
        a, b = np.concatenate([a, mid]), np.concatenate([mid, b])
        ga, gb = np.concatenate([ga, gm]), np.concatenate([gm, gb])
    bound = np.minimum(bound, best)
    return np.where((bound >= -atol) | (best < -atol), best, bound), s_best


def straight_line_rates(P0: np.ndarray, P1: np.ndarray, edges: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """Largest ``|dL/dt|`` (m/s) of each actuator along straight-line steps (module notes).

    Parameters
    ----------
    P0, P1 : ndarray (S, n, 3)
        Start and end of ``S`` steps.
    edges : ndarray (m, 2)
    dt : ndarray (S,)
        Durations (s); a zero duration with motion gives ``inf``.

    Returns
    -------
    ndarray (S, m)
    """
    d0 = P0[:, edges[:, 0]] - P0[:, edges[:, 1]]
    d1 = P1[:, edges[:, 0]] - P1[:, edges[:, 1]]
    D = d1 - d0
    n0, n1, nD = (np.linalg.norm(d, axis=2) for d in (d0, d1, D))
    with np.errstate(invalid="ignore", divide="ignore"):
        # At a zero-length end L = s |D| nearby, so the rate there is |D|, not 0/0. A NaN
        # position (Trajectory rejects them; a direct caller may not) counts as moving, at inf.
        f0 = np.where(n0 > 0, np.abs(np.sum(d0 * D, axis=2)) / n0, nD)
        f1 = np.where(n1 > 0, np.abs(np.sum(d1 * D, axis=2)) / n1, nD)
        per_s = np.maximum(np.nan_to_num(f0, nan=np.inf), np.nan_to_num(f1, nan=np.inf))
        moved = nD != 0
        rate = np.where(moved, per_s / dt[:, None], 0.0)
    return np.where(moved & (dt[:, None] <= 0), np.inf, rate)


def _kabsch(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Rotation ``R``, translation ``t`` minimising ``|A R^T + t - B|``; and the determinant before fixing."""
    ca, cb = A.mean(axis=0), B.mean(axis=0)
    U, _, Vt = np.linalg.svd((A - ca).T @ (B - cb))
    det = float(np.linalg.det(Vt.T @ U.T))
    S = np.diag([1.0, 1.0, 1.0 if det > 0 else -1.0])
    R = Vt.T @ S @ U.T
    return R, cb - ca @ R.T, det


def _result(
    name: str,
    g: np.ndarray,
    frames: np.ndarray,
    member: Callable[[int], tuple[int, ...]],
    where: Callable[[int], str],
    atol: float,
    unit: str = "m",
) -> Any:
    """The worst of the values ``g`` (flat), each of a transition from ``frames[i]``;
    ``member(i)`` and ``where(i)`` describe value ``i`` (called for the worst only)."""
    from .check_common import ClassResult

    g = np.asarray(g, dtype=np.float64).reshape(-1)
    if g.size == 0:
        return ClassResult(name, math.inf, 0, (), "no transition of this kind", True, 0, unit)
    i = int(np.argmin(g))
    worst, k = float(g[i]), int(np.asarray(frames).reshape(-1)[i])
    text = f"{where(i)}, between frames {k} and {k + 1}"
    return ClassResult(name, worst, k, member(i), text, worst >= -atol, int(np.sum(g < -atol)), unit)


def _edge_name(edges: np.ndarray, k: int) -> str:
    return f"actuator {k} ({edges[k, 0]}-{edges[k, 1]})"


def check_between(traj: Any, atol: float, notes: list[str]) -> list[Any]:
    """Check every transition of ``traj`` (module notes); the results to add to the frame check."""
    P, edges, T = traj.positions, traj.edges, traj.n_frames
    m = edges.shape[0]
    rolled = np.zeros(T, dtype=bool) if traj.rolled is None else np.asarray(traj.rolled, dtype=bool)
    version = int(getattr(traj, "format_version", 1))
    nxt = rolled[1:]
    if version < 2 and np.any(nxt):
        notes.append(f"{int(nxt.sum())} rolled frame(s) of a format-1 file mix a step and a roll: not checked between")
        straight = np.flatnonzero(~nxt)
        rolls = np.zeros(0, dtype=np.int64)
    else:
        straight = np.flatnonzero(~nxt)
        rolls = np.flatnonzero(nxt)
    terrain = terrain_from_spec(traj.terrain) if traj.terrain is not None else None
    ground_on = not (traj.extra.get("ground") is not None and not bool(np.asarray(traj.extra["ground"]).reshape(-1)[0]))
    out = []
    S = straight
    A0, A1 = P[S], P[S + 1]
    d0 = A0[:, edges[:, 0]] - A0[:, edges[:, 1]]
    D = (A1[:, edges[:, 0]] - A1[:, edges[:, 1]]) - d0
    DD = np.sum(D * D, axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        s_star = np.clip(np.where(DD > 0, -np.sum(d0 * D, axis=2) / DD, 0.0), 0.0, 1.0)
    Lmin = np.linalg.norm(d0 + s_star[..., None] * D, axis=2)  # (S, m), exact
    frames_e = np.repeat(S, m)
    out.append(
        _result(
            "min_length_between",
            Lmin - traj.min_length,
            frames_e,
            lambda i: (i % m,),
            lambda i: f"{_edge_name(edges, i % m)} at s={s_star.reshape(-1)[i]:.3f}",
            atol,
        )
    )
    out.append(_clearance_between(P, edges, S, traj.diameter, atol))
    if ground_on:
        out.append(_ground(P, S, rolls, terrain, atol))
    if traj.min_angle:
        out.append(_angles_between(P, edges, S, Lmin, float(traj.min_angle), atol))
    if traj.rate_limit is not None:
        dt = traj.time[S + 1] - traj.time[S]
        rate = straight_line_rates(A0, A1, edges, dt)
        out.append(
            _result(
                "rate_from_positions",
                traj.rate_limit - rate,
                frames_e,
                lambda i: (i % m,),
                lambda i: f"{_edge_name(edges, i % m)}: |dL/dt| up to {rate.reshape(-1)[i]:.4g} m/s",
                atol,
                "m/s",
            )
        )
    if version >= 2:
        out.extend(_rolls(P, edges, rolls, terrain, atol))
    return out


def _clearance_between(P: np.ndarray, edges: np.ndarray, S: np.ndarray, diam: float, atol: float) -> Any:
    from .check_common import _ALL_PAIRS_MAX, _disjoint_pairs

    m = edges.shape[0]
    if m * (m - 1) // 2 > _ALL_PAIRS_MAX:
        return _clearance_between_large(P, edges, S, diam, atol)
    a, b = np.triu_indices(m, 1)
    sel = _disjoint_pairs(edges, a, b)
    a, b = a[sel], b[sel]
    if a.size == 0 or S.size == 0:
        return _result("clearance_between", np.zeros(0), S, lambda i: (), str, atol)
    cand_s: list[np.ndarray] = []
    cand_p: list[np.ndarray] = []
    best_lb, best_s, best_pair = math.inf, 0, 0
    per = max(1, _BATCH // a.size)
    for i0 in range(0, S.size, per):
        s = S[i0 : i0 + per]
        X0, X1 = P[s], P[s + 1]
        # A common translation moves no distance: with c the mean displacement of the step's
        # vertices, each end point moves at most |v_i - c| relative to it.
        V = X1 - X0
        move = np.linalg.norm(V - V.mean(axis=1, keepdims=True), axis=2)  # (b, n)
        emove = np.maximum(move[:, edges[:, 0]], move[:, edges[:, 1]])  # (b, m)
        lip = emove[:, a] + emove[:, b]

        def lower(X: np.ndarray) -> np.ndarray:
            c = 0.5 * (X[:, edges[:, 0]] + X[:, edges[:, 1]])
            h = 0.5 * np.linalg.norm(X[:, edges[:, 0]] - X[:, edges[:, 1]], axis=2)
            return np.linalg.norm(c[:, a] - c[:, b], axis=2) - h[:, a] - h[:, b]

        lb = 0.5 * (lower(X0) + lower(X1) - lip) - diam  # <= the clearance value along the step
        fi, pi = np.nonzero(lb < -atol)
        cand_s.append(s[fi])
        cand_p.append(pi)
        j = int(np.argmin(lb))
        if lb.reshape(-1)[j] < best_lb:
            best_lb, best_s, best_pair = float(lb.reshape(-1)[j]), int(s[j // a.size]), j % a.size
    cs, cp = np.concatenate(cand_s), np.concatenate(cand_p)
    if cs.size:
        return _refine_pairs(P, edges, cs, a[cp], b[cp], diam, atol)
    pair = (int(a[best_pair]), int(b[best_pair]))
    text = f"{_edge_name(edges, pair[0])} and {_edge_name(edges, pair[1])} (a lower bound; no pair comes close)"
    return _result("clearance_between", np.array([best_lb]), np.array([best_s]), lambda i: pair, lambda i: text, atol)


def _clearance_between_large(P: np.ndarray, edges: np.ndarray, S: np.ndarray, diam: float, atol: float) -> Any:
    """Large robots: per step, the pairs the frame check's own broad phase finds within
    ``diameter + 2 max displacement`` at the start (a pair farther apart cannot come
    within ``diameter`` during the step: its distance changes at most that much)."""
    from .check_common import _near_pairs

    ks, pa, pb = [], [], []
    for k in S:
        reach = 2.0 * float(np.max(np.linalg.norm(P[k + 1] - P[k], axis=1), initial=0.0))
        pairs = _near_pairs(P[k], edges, diam + reach + 4 * atol)
        ks.append(np.full(len(pairs), k))
        pa.append(pairs[:, 0])
        pb.append(pairs[:, 1])
    if not ks or not sum(len(x) for x in ks):
        return _result("clearance_between", np.zeros(0), S, lambda i: (), lambda i: "no pair comes within reach", atol)
    return _refine_pairs(P, edges, np.concatenate(ks), np.concatenate(pa), np.concatenate(pb), diam, atol)


def _refine_pairs(
    P: np.ndarray, edges: np.ndarray, cs: np.ndarray, pa_: np.ndarray, pb_: np.ndarray, diam: float, atol: float
) -> Any:
    """Exact segment distances of pairs ``(pa_, pb_)`` over steps ``cs``, bisected (module notes)."""
    from .check_common import segment_pair_distance

    a, b = pa_, pb_
    ea, eb = edges[a], edges[b]
    p0a, p0b = P[cs[:, None], ea], P[cs[:, None], eb]  # (k, 2, 3)
    da, db = P[cs[:, None] + 1, ea] - p0a, P[cs[:, None] + 1, eb] - p0b
    c = 0.25 * (da.sum(axis=1) + db.sum(axis=1))[:, None, :]  # any common translation: the pair's mean
    lip = np.max(np.linalg.norm(da - c, axis=2), axis=1) + np.max(np.linalg.norm(db - c, axis=2), axis=1)

    def g(r: np.ndarray, t: np.ndarray) -> np.ndarray:
        tt = t[:, None]
        pa, pb = p0a[r] + tt[:, None] * da[r], p0b[r] + tt[:, None] * db[r]
        return segment_pair_distance(pa[:, 0], pa[:, 1], pb[:, 0], pb[:, 1]) - diam

    bound, s_at = lipschitz_minimum(g, lip, atol)

    def pair_of(q: int) -> tuple[int, ...]:
        return (int(a[q]), int(b[q]))

    def where(q: int) -> str:
        i, j = pair_of(q)
        return f"{_edge_name(edges, i)} and {_edge_name(edges, j)} at s={s_at[q]:.3f}"

    return _result("clearance_between", bound, cs, pair_of, where, atol)


def _line_text(v: np.ndarray, s_at: np.ndarray, i: int) -> str:
    return f"vertex {v[i]} at s={s_at[i]:.3f}"


def _arc_text(s_at: np.ndarray, theta: float, i: int) -> str:
    return f"vertex {i} during the roll (at {s_at[i] * theta:.4f} of {theta:.4f} rad)"


def _ground(P: np.ndarray, S: np.ndarray, rolls: np.ndarray, terrain: Any, atol: float) -> Any:
    n = P.shape[1]
    lip_h = 0.0 if terrain is None else float(terrain.lipschitz)

    def height(xy: np.ndarray) -> np.ndarray:
        return np.zeros(xy.shape[0]) if terrain is None else np.asarray(terrain.height(xy))

    gs: list[np.ndarray] = []
    frames: list[np.ndarray] = []
    verts: list[np.ndarray] = []
    texts: list[Callable[[int], str]] = []
    if S.size and not (terrain is None or isinstance(terrain, FlatGround | Slope)):  # linear ground: frames decide
        k, v = np.repeat(S, n), np.tile(np.arange(n), S.size)
        p0, dp = P[k, v], P[k + 1, v] - P[k, v]
        lip = np.abs(dp[:, 2]) + lip_h * np.linalg.norm(dp[:, :2], axis=1)

        def g_line(r: np.ndarray, t: np.ndarray) -> np.ndarray:
            p = p0[r] + t[:, None] * dp[r]
            return p[:, 2] - height(p[:, :2])

        bound, s_at = lipschitz_minimum(g_line, lip, atol)
        gs.append(bound)
        frames.append(k)
        verts.append(v)
        texts.append(functools.partial(_line_text, v, s_at))
    for k in rolls:  # the arc of each vertex about the fitted axis
        R, t, _ = _kabsch(P[k], P[k + 1])
        w_vec = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
        theta = math.atan2(0.5 * np.linalg.norm(w_vec), 0.5 * (np.trace(R) - 1.0))
        if theta <= 0 or np.linalg.norm(w_vec) == 0:
            continue
        w = w_vec / np.linalg.norm(w_vec)
        # a point c on the axis: (I - R) c = t, least squares (the axis direction is in the null space)
        c = np.linalg.lstsq(np.eye(3) - R, t, rcond=None)[0]
        r0 = P[k] - c
        par = (r0 @ w)[:, None] * w
        perp = r0 - par
        cross = np.cross(w, perp)
        lip = np.linalg.norm(perp, axis=1) * theta * (1.0 + lip_h)

        def g_arc(r: np.ndarray, s: np.ndarray, perp=perp, par=par, cross=cross, c=c, theta=theta) -> np.ndarray:
            phi = (s * theta)[:, None]
            p = c + par[r] + np.cos(phi) * perp[r] + np.sin(phi) * cross[r]
            return p[:, 2] - height(p[:, :2])

        bound, s_at = lipschitz_minimum(g_arc, lip, atol)
        gs.append(bound)
        frames.append(np.full(n, k))
        verts.append(np.arange(n))
        texts.append(functools.partial(_arc_text, s_at, theta))
    if not gs:
        return _result("ground_between", np.zeros(0), np.zeros(0, np.int64), lambda i: (), str, atol)
    offsets = np.cumsum([0] + [g.size for g in gs])
    allv = np.concatenate(verts)

    def where(i: int) -> str:
        part = int(np.searchsorted(offsets, i, side="right") - 1)
        return texts[part](i - int(offsets[part]))

    return _result("ground_between", np.concatenate(gs), np.concatenate(frames), lambda i: (int(allv[i]),), where, atol)


def _angles_between(
    P: np.ndarray, edges: np.ndarray, S: np.ndarray, Lmin: np.ndarray, min_angle: float, atol: float
) -> Any:
    from .check_common import _incident_angle_triples

    tri = _incident_angle_triples(edges, P.shape[1])
    if tri.size == 0 or S.size == 0:
        return _result("angle_between", np.zeros(0), np.zeros(0, np.int64), lambda i: (), str, atol, "rad")
    k = np.repeat(S, tri.shape[0])
    j = np.tile(np.arange(tri.shape[0]), S.size)
    col = np.repeat(np.arange(S.size), tri.shape[0])
    v, ka, kb, oa, ob = (tri[j, c] for c in range(5))
    u0, du = P[k, oa] - P[k, v], (P[k + 1, oa] - P[k + 1, v]) - (P[k, oa] - P[k, v])
    w0, dw = P[k, ob] - P[k, v], (P[k + 1, ob] - P[k + 1, v]) - (P[k, ob] - P[k, v])
    with np.errstate(divide="ignore", invalid="ignore"):
        lip = np.linalg.norm(du, axis=1) / Lmin[col, ka] + np.linalg.norm(dw, axis=1) / Lmin[col, kb]
    lip = np.nan_to_num(lip, nan=np.inf, posinf=np.inf)  # not the largest float: inf stops the bisection

    def g(r: np.ndarray, s: np.ndarray) -> np.ndarray:
        u, w = u0[r] + s[:, None] * du[r], w0[r] + s[:, None] * dw[r]
        nu, nw = np.linalg.norm(u, axis=1), np.linalg.norm(w, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.clip(np.sum(u * w, axis=1) / (nu * nw), -1.0, 1.0)
        return np.where((nu > 0) & (nw > 0), np.arccos(cos), 0.0) - min_angle

    bound, s_at = lipschitz_minimum(g, lip, atol)

    def where(i: int) -> str:
        pair = f"{_edge_name(edges, int(ka[i]))} and {_edge_name(edges, int(kb[i]))}"
        return f"vertex {v[i]} between {pair} at s={s_at[i]:.3f}"

    return _result("angle_between", bound, k, lambda i: (int(v[i]), int(ka[i]), int(kb[i])), where, atol, "rad")


def _rolls(P: np.ndarray, edges: np.ndarray, rolls: np.ndarray, terrain: Any, atol: float) -> list[Any]:
    d = P[:, edges[:, 0]] - P[:, edges[:, 1]]
    L = np.linalg.norm(d, axis=2)
    change = np.abs(L[rolls + 1] - L[rolls]) if rolls.size else np.zeros((0, edges.shape[0]))
    g_len = -change.max(axis=1) if rolls.size else np.zeros(0)
    e_len = change.argmax(axis=1) if rolls.size else np.zeros(0, np.int64)
    lengths = _result(
        "roll_lengths",
        g_len,
        rolls,
        lambda i: (int(e_len[i]),),
        lambda i: f"{_edge_name(edges, int(e_len[i]))} changes by {change[i].max():.3g} m",
        atol,
    )
    fit: list[float] = []
    lands: list[float] = []
    where_fit: list[str] = []
    where_land: list[str] = []
    members_land: list[tuple[int, ...]] = []

    def height(p: np.ndarray) -> np.ndarray:
        return p[:, 2] - (0.0 if terrain is None else np.asarray(terrain.height(p[:, :2])))

    for k in rolls:
        R, t, det = _kabsch(P[k], P[k + 1])
        res = float(np.max(np.linalg.norm(P[k] @ R.T + t - P[k + 1], axis=1)))
        fit.append(-res if det > 0 else -math.inf)
        where_fit.append(f"rigid fit residual {res:.3g} m" + ("" if det > 0 else " (a reflection, not a rotation)"))
        h0, h1 = height(P[k]), height(P[k + 1])
        above = np.flatnonzero(h0 > atol)
        if above.size:
            i = int(above[np.argmin(h1[above])])
            lands.append(-float(h1[i]))
            where_land.append(f"vertex {i} lands (height {h1[i]:.3g} m)")
            members_land.append((i,))
        else:
            lands.append(-math.inf)
            where_land.append("every vertex was already on the ground")
            members_land.append(())
    rigid = _result("roll_rigid", np.asarray(fit), rolls, lambda i: (), lambda i: where_fit[i], atol)
    land = _result("roll_lands", np.asarray(lands), rolls, lambda i: members_land[i], lambda i: where_land[i], atol)
    return [lengths, rigid, land]
