"""Broad phase corner cases against brute force: long and zero-length actuators, int32 edges,
a pair exactly at the threshold, and repeated back-offs of the Verlet list.

Every method must return a superset of the pairs closer than the threshold (brute force
over all disjoint pairs with the exact segment distance), and all methods the same pairs.
"""

from __future__ import annotations

import numpy as np
import pytest

from larkit.constraints import broadphase
from larkit.constraints.broadphase import all_pairs, candidate_pairs
from larkit.constraints.clearance import pair_block

METHODS = ("all", "tree", "verlet")


def _near(positions: np.ndarray, edges: np.ndarray, threshold: float) -> set[tuple[int, int]]:
    """Disjoint pairs with segment distance < threshold, pair by pair."""
    pairs = all_pairs(edges)
    d = pair_block(positions, edges, pairs, 0.0).values
    return {(int(a), int(b)) for a, b in pairs[d < threshold]}


def _check_all_methods(positions: np.ndarray, edges: np.ndarray, threshold: float) -> np.ndarray:
    got = {m: candidate_pairs(positions, edges, threshold, method=m) for m in METHODS}
    for m, pairs in got.items():
        assert _near(positions, edges, threshold) <= {tuple(p) for p in pairs.tolist()}, m
        np.testing.assert_array_equal(pairs, got["all"], err_msg=m)
    return got["all"]


@pytest.fixture(autouse=True)
def _fresh_caches(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(broadphase, "_VERLET", {})
    monkeypatch.setattr(broadphase, "_PAIR_CACHE", {})


@pytest.mark.parametrize("seed", range(3))
def test_long_actuators_of_one_length_class(seed: int) -> None:
    """Half-lengths above 1 m, all within a factor 2 (one k-d tree): the search radius is
    2 max(h) + threshold, which must cover midpoints up to two half-lengths apart."""
    rng = np.random.default_rng(seed)
    m = 30
    centre = rng.uniform(0, 8, size=(m, 3))
    direction = rng.normal(size=(m, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    half = rng.uniform(1.5, 2.5, size=m)
    pos = np.concatenate([centre - half[:, None] * direction, centre + half[:, None] * direction])
    edges = np.stack([np.arange(m), np.arange(m, 2 * m)], axis=1)
    for threshold in (0.0, 0.2, 1.0):
        _check_all_methods(pos, edges, threshold)
    # some near pairs have midpoints farther apart than 3 m (beyond 1/h + threshold)
    near = np.array(sorted(_near(pos, edges, 1.0)))
    assert np.linalg.norm(centre[near[:, 0]] - centre[near[:, 1]], axis=1).max() > 3.0


def test_zero_length_actuators_are_points() -> None:
    """Every actuator of zero length (the largest half-length 0): pairs of points within the threshold."""
    rng = np.random.default_rng(7)
    pts = rng.uniform(0, 3, size=(25, 3))
    pos = np.concatenate([pts, pts])
    edges = np.stack([np.arange(25), np.arange(25, 50)], axis=1)
    for threshold in (0.3, 1.0):
        pairs = _check_all_methods(pos, edges, threshold)
        d = np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1)
        assert len(pairs) > 0 and np.all(d <= threshold + 1e-9)


def test_points_exactly_at_the_threshold_are_kept_by_every_method() -> None:
    """Two points (zero-length actuators) 1 m apart and a threshold whose slack-widened limit
    is exactly 1: the pair passes every bound with equality and must be kept."""
    pos = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 0, 0], [1.0, 0, 0]])
    edges = np.array([[0, 2], [1, 3]])
    slack = 1e-12 * (1.0 + 1.0)
    threshold = 1.0 - slack
    while threshold + slack < 1.0:
        threshold = np.nextafter(threshold, 2.0)
    while threshold + slack > 1.0:
        threshold = np.nextafter(threshold, 0.0)
    assert threshold + slack == 1.0
    for m in METHODS:
        assert candidate_pairs(pos, edges, threshold, method=m).tolist() == [[0, 1]], m


def test_int32_edges_give_the_pairs_of_their_own_graph() -> None:
    """A star of four actuators at vertex 0 in int32 has the bytes of two disjoint actuators
    (1-2, 3-4) in int64: the cached pair list must not be shared between them."""
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], float)
    disjoint = np.array([[1, 2], [3, 4]], dtype=np.int64)
    star = np.array([[1, 0], [2, 0], [3, 0], [4, 0]], dtype=np.int32)
    assert disjoint.tobytes() == star.tobytes()
    for method in METHODS:
        assert candidate_pairs(pos, disjoint, 5.0, method=method).tolist() == [[0, 1]], method
        assert candidate_pairs(pos, star, 5.0, method=method).tolist() == [], method  # all meet at 0
        assert candidate_pairs(pos, star.astype(np.int64), 5.0, method=method).tolist() == [], method


def test_verlet_list_through_repeated_back_offs() -> None:
    """A robot moving more than the skin at every call: the list is outgrown at once again and
    again (back-offs of growing length), and every call still returns the tree's pairs."""
    rng = np.random.default_rng(3)
    m = 60
    centre = rng.uniform(0, 4, size=(m, 3))
    d = rng.normal(size=(m, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pos = np.concatenate([centre - 0.3 * d, centre + 0.3 * d])
    edges = np.stack([np.arange(m), np.arange(m, 2 * m)], axis=1)
    key = edges.astype(np.int64).tobytes()
    lengths = []
    for _ in range(80):
        pos = pos + 0.2 * rng.normal(size=pos.shape)
        a = candidate_pairs(pos, edges, 0.1, method="verlet")
        np.testing.assert_array_equal(a, candidate_pairs(pos, edges, 0.1, method="tree"))
        lengths.append(broadphase._VERLET[key].backoff_len)
    assert len(set(lengths)) >= 3  # backed off at least twice, each time longer


def _box_gap(positions: np.ndarray, edges: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Gap between the two actuators' axis-aligned bounding boxes, a lower bound of their distance."""
    lo = np.minimum(positions[edges[:, 0]], positions[edges[:, 1]])
    hi = np.maximum(positions[edges[:, 0]], positions[edges[:, 1]])
    a, b = pairs[:, 0], pairs[:, 1]
    return np.linalg.norm(np.maximum(0.0, np.maximum(lo[b] - hi[a], lo[a] - hi[b])), axis=1)


def _sphere_gap(positions: np.ndarray, edges: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """|c_a - c_b| - h_a - h_b: the bounding spheres' gap, the other lower bound of the distance."""
    c = 0.5 * (positions[edges[:, 0]] + positions[edges[:, 1]])
    h = 0.5 * np.linalg.norm(positions[edges[:, 1]] - positions[edges[:, 0]], axis=1)
    a, b = pairs[:, 0], pairs[:, 1]
    return np.linalg.norm(c[a] - c[b], axis=1) - h[a] - h[b]


@pytest.mark.parametrize("threshold", [-0.1, -1e-12, 0.0, 0.05, 0.5])
def test_every_candidate_may_be_closer_than_the_threshold(threshold: float) -> None:
    """The broad phase drops pairs that cannot be closer than the threshold: no candidate's
    box gap exceeds it (beyond round-off), and a negative threshold leaves none."""
    rng = np.random.default_rng(1)
    m = 40
    centre = rng.uniform(0, 3, size=(m, 3))
    d = rng.normal(size=(m, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    half = rng.uniform(0.05, 0.4, size=m)[:, None]
    pos = np.concatenate([centre - half * d, centre + half * d])
    edges = np.stack([np.arange(m), np.arange(m, 2 * m)], axis=1)
    for method in METHODS:
        pairs = candidate_pairs(pos, edges, threshold, method=method)
        if threshold < 0:
            assert pairs.shape == (0, 2), method
        else:
            assert len(pairs) > 0 and np.all(_box_gap(pos, edges, pairs) <= threshold + 1e-9), method
            assert np.all(_sphere_gap(pos, edges, pairs) <= threshold + 1e-9), method
            assert _near(pos, edges, threshold) <= {tuple(p) for p in pairs.tolist()}, method


def test_an_infinite_threshold_gives_every_disjoint_pair() -> None:
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 5, 0], [1, 5, 0], [9, 9, 9], [9, 9, 8]], float)
    edges = np.array([[0, 1], [2, 3], [4, 5], [1, 2]])
    want = [[0, 1], [0, 2], [1, 2], [2, 3]]  # actuator 3 (1-2) touches actuators 0 and 1
    for method in ("auto", *METHODS):
        assert candidate_pairs(pos, edges, np.inf, method=method).tolist() == want, method


@pytest.mark.parametrize("m", [0, 1])
def test_no_pair_without_two_actuators(m: int) -> None:
    pos = np.array([[0, 0, 0], [1, 0, 0]], float)
    edges = np.array([[0, 1]][:m], dtype=np.int64).reshape(m, 2)
    for method in ("auto", *METHODS):
        assert candidate_pairs(pos, edges, 0.5, method=method).shape == (0, 2), method


def test_auto_takes_the_cached_list_up_to_small_pairs_and_the_verlet_list_above() -> None:
    """The documented choice: 'all' (the cached pair list) while m (m - 1) / 2 <= SMALL_PAIRS,
    the Verlet list above (the all-pairs list costs O(m^2) memory)."""
    rng = np.random.default_rng(5)
    for m, big in ((200, False), (201, True)):  # 19,900 and 20,100 pairs: either side of 20,000
        assert (m * (m - 1) // 2 > broadphase.SMALL_PAIRS) == big
        centre = rng.uniform(0, 6, size=(m, 3))
        pos = np.concatenate([centre, centre + 0.2])
        edges = np.stack([np.arange(m), np.arange(m, 2 * m)], axis=1)
        broadphase._VERLET.clear()
        broadphase._PAIR_CACHE.clear()
        auto = candidate_pairs(pos, edges, 0.1)
        np.testing.assert_array_equal(auto, candidate_pairs(pos, edges, 0.1, method="tree"))
        assert (len(broadphase._VERLET), len(broadphase._PAIR_CACHE)) == ((1, 0) if big else (0, 1))


@pytest.mark.parametrize("method", METHODS)
def test_equal_actuators_just_inside_the_threshold(method: str) -> None:
    """Collinear actuators of equal length 1e-13 closer than the threshold: their midpoints are
    exactly 2 h + gap apart, at the edge of the trees' search radius 2 max(h) + threshold."""
    pos = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.25, 0, 0], [2.25, 0, 0], [0.0, 3.0, 0], [1.0, 3.0, 0]])
    edges = np.array([[0, 1], [2, 3], [4, 5]])
    threshold = 0.25 + 1e-13
    assert _near(pos, edges, threshold) == {(0, 1)}
    assert candidate_pairs(pos, edges, threshold, method=method).tolist() == [[0, 1]]


def test_verlet_list_after_a_far_translation_and_a_larger_threshold() -> None:
    """Built near the origin, then the robot translated 1e5 m (no relative motion) and asked for
    a threshold just above the pair's distance: the list, which stops 5e-8 m short of the pair,
    may not be reused (the round-off slack grows with the coordinates)."""
    pos, edges = np.array([[0, 0, 0], [1, 0, 0], [1.5, 0, 0], [2.5, 0, 0]], float), np.array([[0, 1], [2, 3]])
    gap = 0.5
    slack = 1e-12 * (1.0 + 2.5)
    reach = 4.0 * broadphase.VERLET_SKIN * 0.5
    assert candidate_pairs(pos, edges, gap - reach - slack - 5e-8, method="verlet").shape == (0, 2)
    far = pos + np.array([1e5, 0.0, 0.0])
    asked = gap + 1e-8
    assert _near(far, edges, asked) == {(0, 1)}
    for method in METHODS:
        assert candidate_pairs(far, edges, asked, method=method).tolist() == [[0, 1]], method
