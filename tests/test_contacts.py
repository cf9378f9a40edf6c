"""Contacts and the support polygon, against scipy's hull and brute-force distances."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from larkit.locomotion.contacts import contact_rows, contact_vertices, height_above_ground, support_polygon
from larkit.terrain import Slope
from larkit.tolerances import TOL


def _on_ground(xy: np.ndarray) -> np.ndarray:
    return np.column_stack([xy, np.zeros(len(xy))])


def test_contact_vertices_flat_threshold():
    p = np.array([[0, 0, 0.0], [1, 0, TOL.contact_atol * 0.5], [0, 1, TOL.contact_atol * 2], [1, 1, -1e-9]])
    assert contact_vertices(p).tolist() == [0, 1, 3]


def test_contact_vertices_on_a_slope():
    slope = Slope((0.5, 0.0))
    p = np.array([[2.0, 0, 1.0], [2.0, 1, 1.1], [0, 0, 0.0]])
    assert height_above_ground(p, slope) == pytest.approx([0.0, 0.1, 0.0])
    assert contact_vertices(p, slope).tolist() == [0, 2]


def test_contact_rows_hold_all_three_coordinates():
    C = contact_rows(4, np.array([1, 3])).toarray()
    assert C.shape == (6, 12)
    assert np.array_equal(np.flatnonzero(C.sum(axis=0)), [3, 4, 5, 9, 10, 11])
    assert np.all(C.sum(axis=1) == 1)


def test_hull_of_square_drops_interior_and_collinear_points():
    xy = np.array([[0, 0], [2, 0], [1, 0], [2, 2], [0, 2], [1, 1], [2, 1], [0, 0]], dtype=float)
    poly = support_polygon(_on_ground(xy), np.arange(len(xy)))
    assert sorted(poly.points.tolist()) == [[0, 0], [0, 2], [2, 0], [2, 2]]
    x, y = poly.points.T
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(4.0)  # CCW
    assert poly.signed_distance([1.0, 1.0]) == pytest.approx(1.0)
    assert poly.signed_distance([1.0, 0.0]) == pytest.approx(0.0, abs=1e-15)
    assert poly.signed_distance([3.0, 3.0]) == pytest.approx(-np.sqrt(2))
    assert poly.contains([2.0, 1.0]) and not poly.contains([2.0 + 2 * TOL.contact_atol, 1.0])


def test_degenerate_supports():
    one = support_polygon(_on_ground(np.array([[1.0, 1.0]])), [0])
    assert one.k == 1 and one.signed_distance([1.0, 1.0]) == 0.0
    assert one.signed_distance([4.0, 5.0]) == pytest.approx(-5.0)
    # Two coincident contacts: still a point.
    dup = support_polygon(_on_ground(np.array([[1.0, 1.0], [1.0, 1.0]])), [0, 1])
    assert dup.k == 1
    # Collinear contacts: the segment between the extremes.
    xy = np.array([[1, 1], [3, 3], [2, 2], [0, 0]], dtype=float)
    seg = support_polygon(_on_ground(xy), np.arange(4))
    assert seg.k == 2 and sorted(seg.vertices.tolist()) == [1, 3]
    assert seg.signed_distance([1.5, 1.5]) == pytest.approx(0.0, abs=1e-15)
    assert seg.signed_distance([1.0, 2.0]) == pytest.approx(-np.sqrt(0.5))
    assert seg.signed_distance([4.0, 3.0]) == pytest.approx(-1.0)
    with pytest.raises(ValueError):
        support_polygon(_on_ground(xy), [])


@pytest.mark.parametrize("seed", range(8))
def test_hull_and_signed_distance_match_scipy_and_brute_force(seed):
    rng = np.random.default_rng(seed)
    xy = rng.normal(size=(rng.integers(3, 12), 2)) * rng.uniform(0.5, 3)
    poly = support_polygon(_on_ground(xy), np.arange(len(xy)))
    hull = ConvexHull(xy)
    assert sorted(poly.vertices.tolist()) == sorted(hull.vertices.tolist())
    # Boundary sampled densely: distance to within the sample spacing.
    ring = np.vstack([poly.points, poly.points[:1]])
    s = np.linspace(0, 1, 20001)[:, None, None]
    samples = (ring[:-1] + s * (ring[1:] - ring[:-1])).reshape(-1, 2)
    spacing = np.max(np.hypot(*np.diff(ring, axis=0).T)) / 20000
    for q in rng.normal(size=(20, 2)) * 3:
        inside = np.all(hull.equations[:, :2] @ q + hull.equations[:, 2] <= 0)
        d = np.min(np.hypot(*(samples - q).T))
        sd = poly.signed_distance(q)
        assert (sd > 0) == inside
        assert abs(abs(sd) - d) <= spacing
