"""Segment-segment distance: hand-made cases, an exact KKT oracle, dense sampling, finite differences."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from larkit.constraints.segments import segment_distance


def oracle(p, q, r, w) -> float:
    """Exact minimum of |p + s(q-p) - r - t(w-r)|^2 on the unit square, by enumerating the
    9 active sets of the box (each coordinate free, at 0 or at 1) and keeping the best
    feasible stationary point: a different route from the candidate scheme under test."""
    d1, d2, d0 = q - p, w - r, p - r
    best = np.inf
    for cs, ct in itertools.product((None, 0.0, 1.0), repeat=2):
        free = []
        if cs is None:
            free.append("s")
        if ct is None:
            free.append("t")
        if free:
            # minimise over the free variables: normal equations of d0 + s d1 - t d2 (fixed ones substituted)
            cols = [d1 if f == "s" else -d2 for f in free]
            M = np.stack(cols, axis=1)
            rhs = -(d0 + (cs or 0.0) * d1 - (ct or 0.0) * d2)
            sol = np.linalg.lstsq(M, rhs, rcond=None)[0]
            vals = dict(zip(free, sol, strict=True))
            s = vals.get("s", cs)
            t = vals.get("t", ct)
        else:
            s, t = cs, ct
        if not (-1e-12 <= s <= 1 + 1e-12 and -1e-12 <= t <= 1 + 1e-12):
            continue
        s, t = min(max(s, 0.0), 1.0), min(max(t, 0.0), 1.0)
        v = d0 + s * d1 - t * d2
        best = min(best, float(v @ v))
    return float(np.sqrt(best))


def dense(p, q, r, w, k: int = 401) -> float:
    g = np.linspace(0, 1, k)
    P = p + g[:, None] * (q - p)
    Q = r + g[:, None] * (w - r)
    return float(np.sqrt(((P[:, None] - Q[None]) ** 2).sum(-1).min()))


def one(p, q, r, w):
    arrs = [np.asarray(v, dtype=float)[None] for v in (p, q, r, w)]
    sd = segment_distance(*arrs)
    return sd.distance[0], sd


CASES = {
    # name: (p, q, r, w, distance)
    "skew interior": ([0, 0, 0], [2, 0, 0], [1, -1, 1], [1, 1, 1], 1.0),
    "crossing": ([0, 0, 0], [2, 0, 0], [1, -1, 0], [1, 1, 0], 0.0),
    "parallel overlap": ([0, 0, 0], [2, 0, 0], [1, 0.5, 0], [3, 0.5, 0], 0.5),
    "parallel opposite": ([0, 0, 0], [2, 0, 0], [3, 0.5, 0], [1, 0.5, 0], 0.5),
    "parallel disjoint": ([0, 0, 0], [1, 0, 0], [3, 0, 0], [4, 0, 0], 2.0),
    "collinear overlap": ([0, 0, 0], [2, 0, 0], [1, 0, 0], [3, 0, 0], 0.0),
    "endpoint to interior": ([0, 0, 0], [2, 0, 0], [1, 0.3, 0], [1, 2, 0], 0.3),
    "T touching": ([0, 0, 0], [2, 0, 0], [1, 0, 0], [1, 0, 2], 0.0),
    "endpoint to endpoint": ([0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 5, 0], np.sqrt(2)),
    "point to segment": ([1, 1, 0], [1, 1, 0], [0, 0, 0], [2, 0, 0], 1.0),
    "point to point": ([1, 1, 1], [1, 1, 1], [0, 1, 1], [0, 1, 1], 1.0),
    "segment to point beyond end": ([0, 0, 0], [1, 0, 0], [3, 0, 4], [3, 0, 4], np.sqrt(4 + 16)),
    "nearly parallel": ([0, 0, 0], [1, 0, 0], [0, 0, 1e-3], [1, 0, 1e-3 + 1e-10], 1e-3),
    "nearly parallel offset": ([0, 0, 0], [1, 0, 0], [-1, 0, 2e-3], [-0.5, 1e-11, 2e-3], np.hypot(0.5, 2e-3)),
    "tiny segment": ([0, 0, 0], [1e-9, 0, 0], [0.5, -1, 0.25], [0.5, 1, 0.25], np.hypot(0.5 - 1e-9, 0.25)),
}


@pytest.mark.parametrize("name", CASES)
def test_special_cases(name: str) -> None:
    p, q, r, w, want = CASES[name]
    for args in ((p, q, r, w), (q, p, r, w), (r, w, p, q), (w, r, q, p)):  # order must not matter
        d, sd = one(*args)
        assert d == pytest.approx(want, abs=1e-14, rel=1e-12), name
        assert np.all(np.isfinite(sd.gradient())) and np.linalg.norm(sd.normal) == pytest.approx(1.0)
        assert 0 <= sd.s[0] <= 1 and 0 <= sd.t[0] <= 1


def random_segments(rng, k: int, kind: str):
    p = rng.normal(size=(k, 3))
    q = p + rng.normal(size=(k, 3))
    r = rng.normal(size=(k, 3))
    w = r + rng.normal(size=(k, 3))
    if kind == "parallel":
        w = r + (q - p) * rng.uniform(-2, 2, size=(k, 1))
    elif kind == "coplanar":
        p[:, 2] = q[:, 2] = r[:, 2] = w[:, 2] = 0.0
    elif kind == "degenerate":
        q[: k // 2] = p[: k // 2]
        w[k // 4 : 3 * k // 4] = r[k // 4 : 3 * k // 4]
    return p, q, r, w


@pytest.mark.parametrize("kind", ["generic", "parallel", "coplanar", "degenerate"])
def test_against_exact_oracle_and_sampling(kind: str) -> None:
    rng = np.random.default_rng({"generic": 1, "parallel": 2, "coplanar": 3, "degenerate": 4}[kind])
    p, q, r, w = random_segments(rng, 300, kind)
    d = segment_distance(p, q, r, w).distance
    want = np.array([oracle(*args) for args in zip(p, q, r, w, strict=True)])
    np.testing.assert_allclose(d, want, atol=1e-12, rtol=1e-12)
    for i in range(0, 300, 15):  # dense sampling can only be above the minimum, and close to it
        s = dense(p[i], q[i], r[i], w[i])
        assert d[i] <= s + 1e-12 and s - d[i] < 2e-2


def test_closest_points_realise_the_distance() -> None:
    rng = np.random.default_rng(5)
    p, q, r, w = random_segments(rng, 500, "generic")
    sd = segment_distance(p, q, r, w)
    c1 = p + sd.s[:, None] * (q - p)
    c2 = r + sd.t[:, None] * (w - r)
    np.testing.assert_allclose(np.linalg.norm(c1 - c2, axis=1), sd.distance, atol=1e-14)
    np.testing.assert_allclose((c1 - c2), sd.distance[:, None] * sd.normal, atol=1e-14)


@pytest.mark.parametrize("kind", ["generic", "coplanar"])
def test_gradient_matches_finite_differences(kind: str) -> None:
    rng = np.random.default_rng(11 if kind == "generic" else 12)
    p, q, r, w = random_segments(rng, 200, kind)
    X = np.concatenate([p, q, r, w], axis=1)
    sd = segment_distance(p, q, r, w)
    keep = sd.distance > 1e-3  # away from the kink at d = 0
    G = sd.gradient()
    h = 1e-6
    fd = np.zeros_like(X)
    for k in range(12):
        e = np.zeros(12)
        e[k] = h
        plus = segment_distance(*np.split(X + e, 4, axis=1)).distance
        minus = segment_distance(*np.split(X - e, 4, axis=1)).distance
        fd[:, k] = (plus - minus) / (2 * h)
    # where the minimiser switches between faces of the square d is still C1; FD is exact to O(h^2)
    np.testing.assert_allclose(G[keep], fd[keep], atol=1e-6)


def test_gradient_of_parallel_overlap_is_the_middle() -> None:
    # non-unique closest points: the chosen gradient is the one at the middle of the overlap
    d, sd = one([0, 0, 0], [2, 0, 0], [1, 0.5, 0], [3, 0.5, 0])
    assert d == pytest.approx(0.5)
    assert sd.s[0] == pytest.approx(0.75) and sd.t[0] == pytest.approx(0.25)
    G = sd.gradient()[0].reshape(4, 3)
    np.testing.assert_allclose(G.sum(axis=0)[:], 0.0, atol=1e-15)  # translation invariance
    np.testing.assert_allclose(G[:2].sum(axis=0), [0, -1, 0])  # moving segment 1 towards segment 2


def test_gradient_translation_invariance_and_touching() -> None:
    rng = np.random.default_rng(8)
    p, q, r, w = random_segments(rng, 100, "degenerate")
    G = segment_distance(p, q, r, w).gradient().reshape(-1, 4, 3)
    np.testing.assert_allclose(G.sum(axis=1), 0.0, atol=1e-12)
    # crossing segments: the normal separates them along (q - p) x (w - r)
    d, sd = one([0, 0, 0], [2, 0, 0], [1, -1, 0], [1, 1, 0])
    assert d == 0.0
    np.testing.assert_allclose(np.abs(sd.normal[0]), [0, 0, 1])
    moved = segment_distance(
        *[np.asarray(v, float)[None] for v in ([0, 0, 0], [2, 0, 0])],
        np.array([[1, -1, 0]]) - 1e-3 * sd.normal,
        np.array([[1, 1, 0]]) - 1e-3 * sd.normal,
    )
    assert moved.distance[0] == pytest.approx(1e-3)
