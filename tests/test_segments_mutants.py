"""The numpy segment distance's closest points, touching normals and silence on degenerate input.

The numpy reference (``kernels.use_jit(False)``, the default path) on inputs where its
branches differ: pairs on a dyadic grid (exact arithmetic, so ties are decided the same
way every time) with points, parallel and touching pairs; point-like segments; touching
pairs, several in one call, at scales far from 1 m; a gap whose square underflows. Each
test checks what must hold of any correct answer: the closest points realise the
distance, each parameter is the clamped projection of the other closest point, the
touching normal is a unit vector normal to both segments, and no floating-point warning.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from larkit import kernels
from larkit.constraints.segments import segment_distance


def _numpy_sd(p, q, r, w):
    """The numpy reference, with any floating-point warning raised as an error."""
    with kernels.use_jit(False), warnings.catch_warnings():
        warnings.simplefilter("error")
        return segment_distance(*(np.atleast_2d(np.asarray(v, dtype=float)) for v in (p, q, r, w)))


def _dyadic_pairs(seed: int, k: int) -> tuple[np.ndarray, ...]:
    """Segment pairs with end points on a grid of quarter metres: generic, a point first or
    second, parallel (incl. collinear) and sharing an end point, in equal shares."""
    rng = np.random.default_rng(seed)
    P = rng.integers(-4, 5, size=(k, 4, 3)).astype(float) / 4
    kind = np.arange(k) % 5
    P[kind == 1, 1] = P[kind == 1, 0]  # the first a point
    P[kind == 2, 3] = P[kind == 2, 2]  # the second a point
    par = kind == 3
    P[par, 3] = P[par, 2] + rng.integers(-2, 3, size=(par.sum(), 1)) / 2 * (P[par, 1] - P[par, 0])
    P[kind == 4, 2] = P[kind == 4, rng.integers(0, 2)]  # the second starts where the first ends or starts
    return tuple(np.ascontiguousarray(P[:, j]) for j in range(4))


def _dense_min(p, q, r, w, n: int = 201) -> np.ndarray:
    """Distance by sampling both segments at n points (above the minimum, by less than
    (|q - p| + |w - r|) / (n - 1))."""
    g = np.linspace(0.0, 1.0, n)
    P = p[:, None, :] + g[None, :, None] * (q - p)[:, None, :]
    Q = r[:, None, :] + g[None, :, None] * (w - r)[:, None, :]
    return np.sqrt(((P[:, :, None, :] - Q[:, None, :, :]) ** 2).sum(-1).min(axis=(1, 2)))


def _projection(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Parameter in [0, 1] of the point of segment [a, b] nearest to x (rows; b != a)."""
    d = b - a
    return np.clip(np.einsum("ij,ij->i", x - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)


@pytest.mark.parametrize("seed", range(3))
def test_closest_points_on_a_dyadic_grid_realise_the_distance(seed: int) -> None:
    """The returned parameters' points are the distance apart, joined by the normal, and
    the distance is at most dense sampling's and at least it minus the sampling step."""
    p, q, r, w = _dyadic_pairs(seed, 600)
    sd = _numpy_sd(p, q, r, w)
    assert np.all((sd.s >= 0) & (sd.s <= 1) & (sd.t >= 0) & (sd.t <= 1))
    P = p + sd.s[:, None] * (q - p)
    Q = r + sd.t[:, None] * (w - r)
    np.testing.assert_allclose(np.linalg.norm(P - Q, axis=1), sd.distance, rtol=0, atol=1e-12)
    apart = sd.distance > 1e-9
    np.testing.assert_allclose(sd.normal[apart] * sd.distance[apart, None], (P - Q)[apart], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(sd.normal, axis=1), 1.0, rtol=0, atol=1e-12)
    brute = _dense_min(p, q, r, w)
    step = (np.linalg.norm(q - p, axis=1) + np.linalg.norm(w - r, axis=1)) / 200
    assert np.all(sd.distance <= brute + 1e-12)
    assert np.all(sd.distance >= brute - step - 1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_a_point_like_segment_pairs_with_the_projection_of_its_chosen_end(seed: int) -> None:
    """A first segment of squared length ~1e-18 of the other's is a point (s = 0 or 1, one
    of its ends): t must then be the closest point of the second segment to that end.
    The ends are a quarter-metre grid's, the tiny direction a multiple of 2^-30."""
    rng = np.random.default_rng(100 + seed)
    k = 400
    p = rng.integers(-4, 5, size=(k, 3)) / 4
    r = rng.integers(-4, 5, size=(k, 3)) / 4
    w = r + rng.integers(1, 5, size=(k, 3)) / 4 * rng.choice([-1.0, 1.0], size=(k, 3))
    q = p + rng.integers(-4, 5, size=(k, 3)) * 2.0**-30
    sd = _numpy_sd(p, q, r, w)
    assert np.all((sd.s == 0.0) | (sd.s == 1.0))
    end = np.where(sd.s[:, None] == 0.0, p, q)
    np.testing.assert_allclose(sd.t, _projection(end, r, w), rtol=0, atol=1e-12)


def test_touching_pairs_in_one_call_get_unit_normals_normal_to_both_without_warnings() -> None:
    """Five pairs crossing or touching at exactly representable points, at different angles
    and lengths (so their cross products differ in size), in one call: distance 0, and
    each normal is a unit vector perpendicular to both of its segments."""
    p = np.array([[-1.0, 0, 0], [0, 0, 0], [-2, -2, 0], [0, 0, 0], [0, -4, 1]])
    q = np.array([[1.0, 0, 0], [4, 0, 0], [2, 2, 0], [0, 0, 0.5], [0, 4, 1]])
    r = np.array([[0.0, -1, 0], [1, -1, 0], [-1, 1, 0], [0, 0, 0], [-0.25, 0, 1]])
    w = np.array([[0.0, 1, 0], [1, 1, 0], [1, -1, 0], [0.5, 0, 0.5], [0.25, 0, 1]])
    sd = _numpy_sd(p, q, r, w)
    np.testing.assert_array_equal(sd.distance, 0.0)
    np.testing.assert_allclose(np.linalg.norm(sd.normal, axis=1), 1.0, rtol=0, atol=1e-12)
    for d in (q - p, w - r):
        unit = d / np.linalg.norm(d, axis=1, keepdims=True)
        np.testing.assert_allclose(np.einsum("ij,ij->i", sd.normal, unit), 0.0, rtol=0, atol=1e-12)


def test_a_gap_whose_square_underflows_gives_the_separating_normal_without_warnings() -> None:
    """Two crossing directions 1e-170 m apart: the squared gap underflows to 0, so the
    pair counts as touching; the normal is still the unit vector along +-z, normal to both."""
    sd = _numpy_sd([0.0, -1, 1e-170], [0.0, 1, 1e-170], [-1.0, 0, 0], [1.0, 0, 0])
    assert sd.distance[0] == pytest.approx(0.0, abs=1e-160)
    np.testing.assert_allclose(np.abs(sd.normal[0]), [0.0, 0.0, 1.0], rtol=0, atol=1e-12)


@pytest.mark.parametrize(("len1", "len2", "sin"), [(0.01, 0.01, 1e-5), (10.0, 0.01, 1e-5), (0.01, 10.0, 1e-3)])
def test_segments_from_a_common_end_at_a_small_angle_get_their_common_normal(len1, len2, sin) -> None:
    """Segments from one point at an angle whose sine (>= 1e-5) is far above the relative
    parallel threshold (1e-7): they touch at the shared end, and the normal must be along
    the cross product, perpendicular to both, whatever their lengths."""
    cos = np.sqrt(1.0 - sin**2)
    d1 = np.array([len1, 0.0, 0.0])
    d2 = len2 * np.array([cos, 0.0, sin])  # in the x-z plane: the cross product is along y
    o = np.zeros(3)
    for args, first, second in (((o, d1, o, d2), d1, d2), ((o, d2, o, d1), d2, d1)):
        sd = _numpy_sd(*args)
        assert sd.distance[0] == 0.0
        np.testing.assert_allclose(np.linalg.norm(sd.normal[0]), 1.0, rtol=0, atol=1e-12)
        for d in (first, second):
            assert abs(sd.normal[0] @ d) / np.linalg.norm(d) < 1e-12


def test_a_point_on_a_segment_gets_a_normal_perpendicular_to_the_segment() -> None:
    """A zero-length segment lying on the other (either order): distance 0, and the normal,
    any unit vector normal to the segment, must be perpendicular to the real segment."""
    seg = (np.array([0.0, 0, 0]), np.array([0.0, 0, 2]))
    dot = np.array([0.0, 0, 1])
    for args, d in (((dot, dot, *seg), seg[1] - seg[0]), ((*seg, dot, dot), seg[1] - seg[0])):
        sd = _numpy_sd(*args)
        assert sd.distance[0] == 0.0
        np.testing.assert_allclose(np.linalg.norm(sd.normal[0]), 1.0, rtol=0, atol=1e-12)
        assert abs(sd.normal[0] @ d) < 1e-12
