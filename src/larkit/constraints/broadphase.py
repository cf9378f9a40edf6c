"""Broad phase for actuator clearance: the pairs that can be closer than a threshold.

Each actuator ``k`` lies in the ball of centre ``c_k`` (its midpoint) and radius ``h_k``
(half its length). For two actuators, every pair of points is at least
``|c_a - c_b| - h_a - h_b`` apart, so a pair whose segment distance is below ``thr`` has
``|c_a - c_b| < h_a + h_b + thr``. We ask k-d trees (scipy's ``cKDTree``, one per class
of half-lengths, see :func:`_sphere_pairs`) for all midpoint pairs within
``max(h_a) + max(h_b) + thr`` and keep those passing the per-pair test. No pair
closer than ``thr`` is dropped (the test, and a second one on axis-aligned bounding boxes,
are proven lower bounds of the distance, with a round-off slack added). On a lattice of
bounded density the number of candidates and the cost grow linearly with the number of
actuators.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from scipy.spatial import cKDTree

from .. import kernels

__all__ = ["all_pairs", "candidate_pairs", "disjoint_mask", "iter_all_pairs"]


def disjoint_mask(edges: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """``(k,)`` bool: the two actuators of each pair share no joint (eq. 2 applies)."""
    e0 = np.ascontiguousarray(edges[:, 0])
    e1 = np.ascontiguousarray(edges[:, 1])
    a0, a1 = e0.take(pairs[:, 0]), e1.take(pairs[:, 0])
    b0, b1 = e0.take(pairs[:, 1]), e1.take(pairs[:, 1])
    return (a0 != b0) & (a0 != b1) & (a1 != b0) & (a1 != b1)


def iter_all_pairs(edges: np.ndarray, chunk: int = 500_000) -> Iterator[np.ndarray]:
    """All pairs ``a < b`` of actuators sharing no joint, in chunks of about ``chunk`` rows."""
    m = edges.shape[0]
    start = 0
    while start < m - 1:
        # rows start..stop-1 pair with everything after them; size ~ (stop-start) * m
        rows = max(1, chunk // max(m - start, 1))
        stop = min(m - 1, start + rows)
        i = np.arange(start, stop)
        counts = m - 1 - i
        a = np.repeat(i, counts)
        b = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts) + a + 1
        pairs = np.stack([a, b], axis=1).astype(np.int64)
        yield pairs[disjoint_mask(edges, pairs)]
        start = stop


def all_pairs(edges: np.ndarray) -> np.ndarray:
    """All pairs ``(k, 2)``, ``a < b``, of actuators sharing no joint (``O(m^2)`` memory)."""
    chunks = list(iter_all_pairs(edges))
    return np.concatenate(chunks) if chunks else np.zeros((0, 2), dtype=np.int64)


def _sphere_pairs(centre: np.ndarray, half: np.ndarray, thr: float, n_classes: int = 4) -> np.ndarray:
    """All pairs ``(k, 2)`` with ``|c_a - c_b| <= h_a + h_b + thr`` (and some more).

    Actuators are grouped by half-length in classes ``(hmax/2, hmax]``, ``(hmax/4,
    hmax/2]``, ... (the last one takes the rest), one k-d tree per class; classes ``i, j``
    are paired within ``hmax_i + hmax_j + thr``. When lengths vary (a morphing robot, long
    actuators beside short ones) the short ones are not searched with the longest one's
    radius; on a uniform lattice this is one ``query_pairs``.
    """
    hmax = float(half.max())
    level = np.zeros(half.shape[0], dtype=np.int64)
    if hmax > 0:
        with np.errstate(divide="ignore"):
            level = np.clip(np.floor(-np.log2(np.maximum(half, 1e-300) / hmax)), 0, n_classes - 1).astype(np.int64)
    if np.all(level == level[0]):  # one class (a uniform lattice): no index mapping
        return cKDTree(centre).query_pairs(2.0 * hmax + thr, output_type="ndarray").astype(np.int64)
    members = [np.flatnonzero(level == c) for c in range(n_classes)]
    classes = [(idx, cKDTree(centre[idx]), float(half[idx].max())) for idx in members if idx.size]
    out = []
    for i, (idx_i, tree_i, h_i) in enumerate(classes):
        p = tree_i.query_pairs(2.0 * h_i + thr, output_type="ndarray")
        out.append(np.stack([idx_i[p[:, 0]], idx_i[p[:, 1]]], axis=1))
        for idx_j, tree_j, h_j in classes[i + 1 :]:
            sdm = tree_i.sparse_distance_matrix(tree_j, h_i + h_j + thr, output_type="ndarray")
            out.append(np.stack([idx_i[sdm["i"]], idx_j[sdm["j"]]], axis=1))
    return np.concatenate(out).astype(np.int64) if out else np.zeros((0, 2), dtype=np.int64)


#: Up to this many disjoint pairs the broad phase tests every pair (a cached list, one
#: vectorised pass) instead of building k-d trees: pyramid34's 5,778 pairs take ~0.1 ms
#: this way against ~0.7 ms through the trees.
SMALL_PAIRS = 20_000

_PAIR_CACHE: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}


def _cached_all_pairs(edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``all_pairs(edges)`` as two contiguous columns, cached per graph (robot-static)."""
    key = np.ascontiguousarray(edges, dtype=np.int64).tobytes()
    hit = _PAIR_CACHE.get(key)
    if hit is None:
        pairs = all_pairs(edges)
        hit = (np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1]))
        if len(_PAIR_CACHE) >= 16:  # a few robots per process; keep it bounded
            _PAIR_CACHE.pop(next(iter(_PAIR_CACHE)))
        _PAIR_CACHE[key] = hit
    return hit


#: Initial skin of the cached neighbour list (Verlet list), as a fraction of the longest
#: half-length; it doubles (up to :data:`VERLET_SKIN_MAX`) when a list is outgrown at once.
VERLET_SKIN = 0.05
VERLET_SKIN_MAX = 0.2
#: Calls served by the plain tree path after a list was outgrown before its first reuse
#: (doubling at each such failure, up to 64 times this).
VERLET_BACKOFF = 8


class _Verlet:
    """One graph's neighbour list and the adaptive policy around it (performance only: the
    pairs returned never depend on it)."""

    def __init__(self) -> None:
        self.pref: np.ndarray | None = None
        self.thr_ref = -np.inf
        self.lim_build = -np.inf
        self.a = self.b = np.zeros(0, dtype=np.int64)
        self.uses = 0
        self.skin = VERLET_SKIN
        self.backoff = 0
        self.backoff_len = VERLET_BACKOFF


_VERLET: dict[bytes, _Verlet] = {}


def _verlet_pairs(
    key: bytes, positions: np.ndarray, edges: np.ndarray, centre: np.ndarray, half: np.ndarray, lim: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """Disjoint pairs, sorted, that pass the sphere test at some ``thr_ref >= lim + 4 D``.

    ``D = max_i |p_i - p_ref_i - c|`` is the largest vertex motion since the list was built at
    ``p_ref``, relative to a common translation ``c`` (which changes neither midpoint
    differences nor half-lengths): those move by at most ``2 D`` and ``D``, so a pair passing the
    sphere test ``|c_a - c_b| - h_a - h_b <= lim`` now passed it at ``lim + 4 D`` then. The
    list is rebuilt (k-d trees, threshold ``lim + 4 skin``) when the motion outgrows it.
    Returns None when the caller should use the plain tree path: a list outgrown before its
    first reuse (the robot moves more than the skin per call) costs more than it saves, so
    the next calls skip it (:data:`VERLET_BACKOFF`, doubling after each such failure) and
    the skin doubles for the next try.
    """
    st = _VERLET.get(key)
    if st is None:
        if len(_VERLET) >= 4:
            _VERLET.pop(next(iter(_VERLET)))
        st = _VERLET[key] = _Verlet()
    if st.backoff > 0:
        st.backoff -= 1
        return None
    if st.pref is not None and st.pref.shape == positions.shape:
        # a common translation changes no midpoint difference nor half-length: measure the
        # motion relative to the centre c of the displacements' bounding box
        d = positions - st.pref
        c = 0.5 * (d.max(axis=0) + d.min(axis=0))
        D = float(np.sqrt(np.max(np.sum((d - c) ** 2, axis=1))))
        # round-off slack of the tests at p_ref (as in candidate_pairs)
        if lim + 4.0 * D * (1.0 + 1e-9) + 2e-12 * (1.0 + float(np.max(np.abs(st.pref)))) <= st.thr_ref:
            st.uses += 1
            return st.a, st.b
        moved_out = 4.0 * D > 0.5 * (st.thr_ref - st.lim_build)  # else the threshold grew: rebuild
        if moved_out and st.uses == 0:  # outgrown at once: back off (longer each time), then try a wider skin
            st.pref, st.backoff = None, st.backoff_len
            st.backoff_len = min(2 * st.backoff_len, 64 * VERLET_BACKOFF)
            st.skin = min(2.0 * st.skin, VERLET_SKIN_MAX)
            return None
        if st.uses > 0:
            st.backoff_len = VERLET_BACKOFF  # the list was reused: the policy works here
    thr_ref = lim + 4.0 * st.skin * float(half.max())
    pairs = _sphere_pairs(centre, half, thr_ref)
    a, b = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
    sq = np.zeros(a.shape[0])
    for k in range(3):
        ck = np.ascontiguousarray(centre[:, k])
        sq += (ck.take(a) - ck.take(b)) ** 2
    keep = np.sqrt(sq) - half.take(a) - half.take(b) <= thr_ref
    pairs = np.stack([a[keep], b[keep]], axis=1)
    pairs = pairs[disjoint_mask(edges, pairs)]
    pairs = pairs[np.argsort(pairs[:, 0] * edges.shape[0] + pairs[:, 1])]
    st.pref, st.thr_ref, st.lim_build, st.uses = positions.copy(), thr_ref, lim, 0
    st.a, st.b = np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1])
    return st.a, st.b


def candidate_pairs(positions: np.ndarray, edges: np.ndarray, threshold: float, *, method: str = "auto") -> np.ndarray:
    """Pairs of actuators sharing no joint whose distance may be below ``threshold``.

    Parameters
    ----------
    positions : ndarray (n, 3), metres
    edges : ndarray (m, 2) int
    threshold : float, metres
        ``inf`` returns every pair sharing no joint.
    method : {"auto", "tree", "all", "verlet"}
        ``"tree"``: k-d trees over the midpoints; ``"all"``: the bounds below on every
        disjoint pair (cached list); ``"verlet"``: a neighbour list cached per graph with a
        skin, rebuilt by the trees when the vertices have moved too far; ``"auto"``:
        ``"all"`` up to :data:`SMALL_PAIRS` pairs, ``"verlet"`` above. All give the same pairs.

    Returns
    -------
    pairs : ndarray (k, 2) int64
        ``a < b``, sorted; a superset of the pairs with segment distance ``< threshold``.
    """
    if not np.isfinite(threshold):
        return all_pairs(edges)
    if threshold < 0 or edges.shape[0] < 2:
        return np.zeros((0, 2), dtype=np.int64)
    positions = np.asarray(positions, dtype=np.float64)  # the slack covers float64 round-off only
    # Round-off slack: the computed midpoints, half-lengths and the tree's distances are
    # each off by a few ulps of the coordinates' magnitude.
    slack = 1e-12 * (1.0 + float(np.max(np.abs(positions))))
    m = edges.shape[0]
    if method == "auto":
        method = "all" if m * (m - 1) // 2 <= SMALL_PAIRS else "verlet"
    if not (method == "all" and kernels.enabled()):  # the kernel computes its own spheres and boxes
        pa = positions[edges[:, 0]]
        pb = positions[edges[:, 1]]
        centre = 0.5 * (pa + pb)
        half = 0.5 * np.linalg.norm(pb - pa, axis=1)
    listed = None
    if method == "verlet":
        key = np.ascontiguousarray(edges, dtype=np.int64).tobytes()
        listed = _verlet_pairs(key, np.asarray(positions, dtype=np.float64), edges, centre, half, threshold + slack)
        method = "verlet" if listed is not None else "tree"
    if method == "all":
        a, b = _cached_all_pairs(edges)  # disjoint and sorted already
    elif listed is not None:
        a, b = listed
    else:
        pairs = _sphere_pairs(centre, half, threshold + slack)
        if pairs.shape[0] == 0:
            return pairs.reshape(0, 2)
        a, b = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
    # Two more lower bounds of the segment distance, cheaper than the exact one: the
    # bounding spheres' gap, then the axis-aligned bounding boxes' gap. Per-coordinate
    # 1-D gathers (a struct of arrays) are several times faster than gathering rows.
    lim = threshold + slack
    if kernels.enabled():
        from ..kernels import _bounds

        keep = _bounds.bounds_keep(
            np.ascontiguousarray(positions, dtype=np.float64),
            np.ascontiguousarray(edges, dtype=np.int64),
            np.ascontiguousarray(a, dtype=np.int64),
            np.ascontiguousarray(b, dtype=np.int64),
            float(lim),
        )
        return _finish(edges, np.stack([a[keep], b[keep]], axis=1), method)
    sq = np.zeros(a.shape[0])
    for k in range(3):
        ck = np.ascontiguousarray(centre[:, k])
        sq += (ck.take(a) - ck.take(b)) ** 2
    keep = np.sqrt(sq) - half.take(a) - half.take(b) <= lim
    a, b = a[keep], b[keep]
    sq = np.zeros(a.shape[0])
    for k in range(3):
        lo = np.minimum(pa[:, k], pb[:, k])
        hi = np.maximum(pa[:, k], pb[:, k])
        sq += np.maximum(np.maximum(lo.take(b) - hi.take(a), lo.take(a) - hi.take(b)), 0.0) ** 2
    keep = sq <= lim * lim
    return _finish(edges, np.stack([a[keep], b[keep]], axis=1), method)


def _finish(edges: np.ndarray, pairs: np.ndarray, method: str) -> np.ndarray:
    """The pairs that passed the bounds, disjoint and sorted."""
    if method in ("all", "verlet"):
        return pairs  # disjoint and sorted already
    pairs = pairs[disjoint_mask(edges, pairs)]
    return pairs[np.argsort(pairs[:, 0] * edges.shape[0] + pairs[:, 1])]
