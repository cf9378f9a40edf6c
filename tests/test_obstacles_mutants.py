"""Segment-obstacle distances, closest points, normals and the obstacle rows, against
independent computations.

The obstacle's closest point to a point is written here from the solid's definition (a
box clamps in its own frame, a cylinder clamps the radius and the height); the segment's
minimum is found by dense sampling refined by a bounded scalar search (the distance along
a segment is convex). On seeded random and hand-made segments (parallel to faces and to
the axis, crossing the rim, touching, entering) the tests check the distance, that the
returned parameter attains it, that the normal is the unit vector from the obstacle's
closest point, the middle of a flat stretch, the gradient by central differences, the
bounding boxes, the broad phase and the block's rows.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from larkit.constraints.obstacles import (
    Box,
    Cylinder,
    candidate_obstacle_pairs,
    obstacle_block,
    pair_values,
    segment_obstacle_distance,
    segment_values,
)
from larkit.errors import InputError


def closest_point(p: np.ndarray, obstacle: Box | Cylinder) -> np.ndarray:
    """The point of the solid nearest to each row of ``p`` ``(k, 3)``."""
    if isinstance(obstacle, Box):
        c, s = math.cos(obstacle.yaw), math.sin(obstacle.yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # local axes as columns
        local = (p - np.asarray(obstacle.center)) @ rot
        half = 0.5 * np.asarray(obstacle.size)
        return np.asarray(obstacle.center) + np.clip(local, -half, half) @ rot.T
    rel = p[:, :2] - np.asarray(obstacle.center)
    r = np.linalg.norm(rel, axis=1)
    shrink = np.where(r > obstacle.radius, obstacle.radius / np.where(r > 0, r, 1.0), 1.0)
    xy = np.asarray(obstacle.center) + rel * shrink[:, None]
    return np.column_stack([xy, np.clip(p[:, 2], obstacle.z_lo, obstacle.z_hi)])


def point_distance(p: np.ndarray, obstacle: Box | Cylinder) -> np.ndarray:
    return np.linalg.norm(p - closest_point(p, obstacle), axis=1)


def segment_minimum(a: np.ndarray, b: np.ndarray, obstacle: Box | Cylinder) -> tuple[float, float, float]:
    """``(d, t_first, t_last)``: the minimum distance over the segment by dense sampling and
    a bounded search around the best sample, and the first and last sampled parameters
    within 1e-9 m of the best sample (the flat stretch, where there is one)."""
    t = np.linspace(0.0, 1.0, 2001)
    d = point_distance(a + t[:, None] * (b - a), obstacle)
    k = int(np.argmin(d))
    res = minimize_scalar(
        lambda s: float(point_distance((a + s * (b - a))[None], obstacle)[0]),
        bounds=(t[max(k - 1, 0)], t[min(k + 1, t.size - 1)]),
        method="bounded",
        options={"xatol": 1e-13},
    )
    best = float(min(d[k], res.fun))
    near = np.flatnonzero(d <= d[k] + 1e-9)
    return best, float(t[near[0]]), float(t[near[-1]])


def _random_case(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray, Box | Cylinder]:
    if k % 2:
        obstacle: Box | Cylinder = Box(
            tuple(rng.normal(size=3)), tuple(rng.uniform(0.2, 2.0, 3)), float(rng.uniform(-np.pi, np.pi))
        )
    else:
        z = float(rng.normal())
        obstacle = Cylinder(tuple(rng.normal(size=2)), float(rng.uniform(0.2, 1.0)), z, z + float(rng.uniform(0.2, 2)))
    a = 2.0 * rng.normal(size=3)
    kind = (k // 2) % 5
    if kind == 0:
        b = 2.0 * rng.normal(size=3)
    elif kind == 4:  # short (5 to 60 cm), near the obstacle
        lo, hi = obstacle.aabb()
        a = 0.5 * (lo + hi) + rng.normal(size=3)
        u = rng.normal(size=3)
        b = a + rng.uniform(0.05, 0.6) * u / np.linalg.norm(u)
    elif kind == 1:  # vertical: along the cylinder's axis, along four box faces
        b = a + np.array([0.0, 0.0, rng.uniform(-2.0, 2.0)])
    elif kind == 2:  # horizontal: along the box's top and bottom
        b = a + np.array([rng.normal(), rng.normal(), 0.0])
    else:  # through or past the obstacle's centre
        lo, hi = obstacle.aabb()
        centre = 0.5 * (lo + hi)
        b = centre + rng.uniform(0.2, 1.5) * (centre - a)
    return a, b, obstacle


@pytest.mark.parametrize("seed", range(3))
def test_distance_parameter_and_normal_against_the_solids_closest_point(seed: int) -> None:
    """Per random pair: the distance is the sampled minimum, the returned parameter's point
    is at that distance, the normal is the unit vector from the solid's closest point to
    it, and it is exactly zero where the segment touches or enters the solid."""
    rng = np.random.default_rng(seed)
    for k in range(60):
        a, b, obstacle = _random_case(rng, k)
        od = segment_obstacle_distance(a, b, obstacle)
        want, _, _ = segment_minimum(a, b, obstacle)
        assert od.distance[0] == pytest.approx(want, abs=1e-9), (k, obstacle, a, b)
        assert 0.0 <= od.t[0] <= 1.0
        p = a + od.t[0] * (b - a)
        c = closest_point(p[None], obstacle)[0]
        assert np.linalg.norm(p - c) == pytest.approx(od.distance[0], abs=1e-12)
        if od.distance[0] > 1e-9:
            np.testing.assert_allclose(od.normal[0], (p - c) / np.linalg.norm(p - c), rtol=0, atol=1e-9)
        else:
            np.testing.assert_array_equal(od.normal[0], 0.0)


def test_many_segments_in_one_call_equal_one_at_a_time() -> None:
    """Rows are independent: a batch of pairs (some inside, some parallel to faces) gives
    each row what the row alone gives."""
    rng = np.random.default_rng(7)
    for obstacle in (Box((0.3, -0.2, 0.5), (1.0, 0.6, 0.8), 0.4), Cylinder((0.2, 0.1), 0.5, 0.0, 1.0)):
        a = rng.uniform(-2, 2, size=(40, 3))
        b = rng.uniform(-2, 2, size=(40, 3))
        b[::4] = a[::4] + np.array([0.0, 0.0, 1.5])
        b[1::4] = a[1::4] + np.array([1.5, 0.0, 0.0])
        batch = segment_obstacle_distance(a, b, obstacle)
        for i in range(40):
            one = segment_obstacle_distance(a[i], b[i], obstacle)
            assert batch.distance[i] == pytest.approx(one.distance[0], abs=1e-12)
            assert batch.t[i] == pytest.approx(one.t[0], abs=1e-9)
            np.testing.assert_allclose(batch.normal[i], one.normal[0], rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(2))
def test_gradient_matches_central_differences(seed: int) -> None:
    """dd/da and dd/db (envelope theorem) against central differences of the distance,
    where the segment is clear of the solid by 1 cm or more."""
    rng = np.random.default_rng(20 + seed)
    h = 1e-6
    checked = 0
    for k in range(40):
        a, b, obstacle = _random_case(rng, k)
        od = segment_obstacle_distance(a, b, obstacle)
        if od.distance[0] < 1e-2:
            continue
        x = np.concatenate([a, b])
        fd = np.zeros(6)
        for i in range(6):
            e = np.zeros(6)
            e[i] = h
            plus = segment_obstacle_distance((x + e)[:3], (x + e)[3:], obstacle).distance[0]
            minus = segment_obstacle_distance((x - e)[:3], (x - e)[3:], obstacle).distance[0]
            fd[i] = (plus - minus) / (2 * h)
        np.testing.assert_allclose(od.gradient()[0], fd, rtol=0, atol=2e-5)
        checked += 1
    assert checked >= 15


BOX = Box((0.0, 0.0, 0.5), (2.0, 1.0, 1.0), 0.0)  # |x| <= 1, |y| <= 0.5, 0 <= z <= 1
CYL = Cylinder((0.0, 0.0), 0.5, 0.0, 1.0)


@pytest.mark.parametrize(
    ("a", "b", "obstacle", "distance", "t_from", "t_to"),
    [
        # along the box's +y face, 1 m beside it, from x = -3 to x = 0.5: flat for x in [-1, 0.5]
        ([-3.0, 1.5, 0.5], [0.5, 1.5, 0.5], BOX, 1.0, 2.0 / 3.5, 1.0),
        # the same reversed, and over the top (z = 2) from x = 0 to x = 4: flat for x in [0, 1]
        ([0.5, 1.5, 0.5], [-3.0, 1.5, 0.5], BOX, 1.0, 0.0, 1.5 / 3.5),
        ([0.0, 0.0, 2.0], [4.0, 0.0, 2.0], BOX, 1.0, 0.0, 0.25),
        # vertical beside the cylinder from z = -1 to z = 0.5: flat for z in [0, 0.5]
        ([2.0, 0.0, -1.0], [2.0, 0.0, 0.5], CYL, 1.5, 2.0 / 3.0, 1.0),
        # horizontal over the cylinder's top: flat over the disc, x in [-0.5, 0.5] of [-2, 1]
        ([-2.0, 0.0, 1.25], [1.0, 0.0, 1.25], CYL, 0.25, 1.5 / 3.0, 2.5 / 3.0),
    ],
)
def test_a_flat_stretch_takes_its_middle(a, b, obstacle, distance, t_from, t_to) -> None:
    """Where the minimum is attained on a whole stretch, the parameter is its middle (its
    gradient the average of the one-sided ones), the stretch found here by sampling."""
    a, b = np.asarray(a), np.asarray(b)
    od = segment_obstacle_distance(a, b, obstacle)
    assert od.distance[0] == pytest.approx(distance, abs=1e-12)
    _, first, last = segment_minimum(a, b, obstacle)
    assert first == pytest.approx(t_from, abs=1e-3) and last == pytest.approx(t_to, abs=1e-3)
    assert od.t[0] == pytest.approx(0.5 * (t_from + t_to), abs=1e-9)
    p = a + od.t[0] * (b - a)
    c = closest_point(p[None], obstacle)[0]
    np.testing.assert_allclose(od.normal[0], (p - c) / distance, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("a", "b", "obstacle"),
    [
        ([-3.0, 0.0, 0.5], [3.0, 0.0, 0.5], BOX),  # through
        ([0.0, 0.0, 0.5], [0.2, 0.1, 0.6], BOX),  # inside
        ([-2.0, 0.5, 1.0], [2.0, 0.5, 1.0], BOX),  # along an edge
        ([-1.0, 0.0, 0.5], [1.0, 0.0, 0.5], CYL),  # through
        ([0.5, -1.0, 0.5], [0.5, 1.0, 0.5], CYL),  # tangent to the side
        ([0.0, 0.0, 1.0], [0.0, 0.0, 3.0], CYL),  # from the top's centre upwards
    ],
)
def test_touching_or_entering_gives_zero_distance_and_a_zero_gradient(a, b, obstacle) -> None:
    od = segment_obstacle_distance(np.asarray(a, float), np.asarray(b, float), obstacle)
    assert od.distance[0] == 0.0
    np.testing.assert_array_equal(od.normal[0], 0.0)
    np.testing.assert_array_equal(od.gradient()[0], 0.0)
    p = np.asarray(a, float) + od.t[0] * (np.asarray(b, float) - np.asarray(a, float))
    assert point_distance(p[None], obstacle)[0] == 0.0


def test_rim_pieces_are_minimised_to_round_off() -> None:
    """Segments passing beside and above a cylinder's rim, whose closest point is on the
    rim circle (neither beside the side nor over a cap): the distance to 1e-12 of the
    bounded search's."""
    rng = np.random.default_rng(3)
    for _ in range(40):
        centre = rng.uniform(-1.0, 1.0, size=2)
        cyl = Cylinder(tuple(centre), 0.4, 0.0, 1.0)
        ang = rng.uniform(0, 2 * np.pi)
        out = np.array([np.cos(ang), np.sin(ang), 0.0])
        side = np.array([-np.sin(ang), np.cos(ang), 0.0])
        rim = np.array([*centre, 1.0]) + 0.4 * out
        mid = rim + rng.uniform(0.05, 0.5) * out + np.array([0, 0, rng.uniform(0.05, 0.5)])
        tilt = rng.uniform(-0.3, 0.3) * out + rng.uniform(-0.3, 0.3) * np.array([0, 0, 1.0])
        a, b = mid - (side + tilt), mid + (side + tilt)
        od = segment_obstacle_distance(a, b, cyl)
        want, _, _ = segment_minimum(a, b, cyl)
        assert od.distance[0] == pytest.approx(want, abs=1e-12)
        c = closest_point((a + od.t[0] * (b - a))[None], cyl)[0]  # on the rim: the premise holds
        assert np.hypot(*(c[:2] - centre)) == pytest.approx(0.4, abs=1e-12) and c[2] == 1.0


def test_bounding_boxes_hold_the_solid_tightly() -> None:
    """Samples of the solid's surface lie within its bounds, and every face of the bounds
    is touched by the solid (to 1e-12)."""
    rng = np.random.default_rng(4)
    for yaw in (0.0, 0.3, -1.2, 2.5, np.pi / 2):
        box = Box((0.5, -1.0, 0.25), (1.4, 0.6, 0.5), yaw)
        u = rng.uniform(-1, 1, size=(4000, 3))
        u[np.arange(4000), rng.integers(0, 3, 4000)] = rng.choice([-1.0, 1.0], 4000)  # on the surface
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        local = np.concatenate([u, corners]) * 0.5 * np.asarray(box.size)
        c, s = math.cos(yaw), math.sin(yaw)
        world = np.asarray(box.center) + local @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        lo, hi = box.aabb()
        assert np.all(world >= lo - 1e-12) and np.all(world <= hi + 1e-12)
        np.testing.assert_allclose(world.min(axis=0), lo, rtol=0, atol=1e-12)
        np.testing.assert_allclose(world.max(axis=0), hi, rtol=0, atol=1e-12)
    cyl = Cylinder((0.5, -1.0), 0.3, -0.2, 0.7)
    ang = np.linspace(0, 2 * np.pi, 3601)
    rim = np.column_stack([0.5 + 0.3 * np.cos(ang), -1.0 + 0.3 * np.sin(ang)])
    lo, hi = cyl.aabb()
    np.testing.assert_allclose(lo, [*rim.min(axis=0), -0.2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(hi, [*rim.max(axis=0), 0.7], rtol=0, atol=1e-12)


def test_the_broad_phase_keeps_every_near_pair_and_drops_those_whose_bounds_are_apart() -> None:
    """candidate_obstacle_pairs against brute force: every (edge, obstacle) pair closer than
    thr is kept; a pair is dropped exactly when its axis-aligned boxes are thr or more apart."""
    rng = np.random.default_rng(9)
    positions = rng.uniform(-3, 3, size=(30, 3))
    edges = np.array([(i, j) for i in range(30) for j in range(i + 1, 30) if rng.uniform() < 0.08])
    obstacles = (Box((0.0, 0.0, 0.0), (1.0, 2.0, 0.5), 0.7), Cylinder((1.5, -1.0), 0.4, -1.0, 0.5))
    for thr in (0.05, 0.4, 1.5):
        got = {tuple(p) for p in candidate_obstacle_pairs(positions, edges, obstacles, thr)}
        for e, (i, j) in enumerate(edges):
            seg_lo, seg_hi = np.minimum(positions[i], positions[j]), np.maximum(positions[i], positions[j])
            for o, obstacle in enumerate(obstacles):
                d = segment_obstacle_distance(positions[i], positions[j], obstacle).distance[0]
                lo, hi = obstacle.aabb()
                gap = np.linalg.norm(np.maximum(0.0, np.maximum(lo - seg_hi, seg_lo - hi)))
                if d < thr:
                    assert (e, o) in got
                assert ((e, o) in got) == (gap < thr + 1e-8), (thr, e, o, gap)
    every = candidate_obstacle_pairs(positions, edges, obstacles, np.inf)
    assert every.dtype == np.int64
    assert {tuple(p) for p in every} == {(e, o) for e in range(len(edges)) for o in range(2)}
    for empty in (
        candidate_obstacle_pairs(positions, edges, (), 1.0),
        candidate_obstacle_pairs(positions, np.zeros((0, 2), np.int64), obstacles, 1.0),
    ):
        assert empty.shape == (0, 2) and empty.dtype == np.int64


def test_block_rows_values_members_columns_and_gradients() -> None:
    """obstacle_block: one row per (edge, obstacle) with d - diameter / 2 < within, the
    value and gradient of that pair's distance, members (edge, obstacle, -1), the columns
    of the edge's two vertices; pair_values and segment_values agree with it."""
    rng = np.random.default_rng(12)
    positions = rng.uniform(-2, 2, size=(12, 3))
    edges = np.array([(i, (i + 1) % 12) for i in range(12)] + [(0, 6), (3, 9)])
    obstacles = (Box((0.5, 0.0, 0.0), (1.0, 1.0, 1.0), 0.2), Cylinder((-1.0, 0.5), 0.3, -2.0, 0.0))
    diameter = 0.1
    for within in (np.inf, 0.5, 1.2):
        blk = obstacle_block(positions, edges, obstacles, diameter, within)
        want = {}
        for e, (i, j) in enumerate(edges):
            for o, obstacle in enumerate(obstacles):
                od = segment_obstacle_distance(positions[i], positions[j], obstacle)
                if od.distance[0] - 0.05 < within:
                    want[(e, o)] = (od.distance[0] - 0.05, od.gradient()[0])
        got = [tuple(m[:2]) for m in blk.members]
        assert sorted(got) == sorted(want) and len(got) == len(want)
        assert np.all(blk.members[:, 2] == -1) and blk.members.dtype == np.int64
        for row, key in enumerate(got):
            value, grad = want[key]
            assert blk.values[row] == pytest.approx(value, abs=1e-12)
            np.testing.assert_allclose(blk.vals[row], grad, rtol=0, atol=1e-12)
            i, j = edges[key[0]]
            np.testing.assert_array_equal(blk.cols[row], [3 * i, 3 * i + 1, 3 * i + 2, 3 * j, 3 * j + 1, 3 * j + 2])
    pairs = np.array([[0, 1], [5, 0], [0, 0], [13, 1], [2, 1]])
    values, grads = pair_values(positions, edges, obstacles, pairs, diameter)
    for row, (e, o) in enumerate(pairs):
        od = segment_obstacle_distance(positions[edges[e, 0]], positions[edges[e, 1]], obstacles[o])
        assert values[row] == pytest.approx(od.distance[0] - 0.05, abs=1e-12)
        np.testing.assert_allclose(grads[row], od.gradient()[0], rtol=0, atol=1e-12)
    v2, g2 = segment_values(
        positions[edges[pairs[:, 0], 0]], positions[edges[pairs[:, 0], 1]], pairs[:, 1], obstacles, diameter
    )
    np.testing.assert_array_equal(v2, values)
    np.testing.assert_array_equal(g2, grads)
    far = obstacle_block(positions, edges, (Box((50.0, 0, 0), (1, 1, 1)),), diameter, 0.5)
    assert far.values.shape == (0,) and far.members.shape == (0, 3) and far.cols.shape == (0, 6)
    assert far.members.dtype == np.int64 and far.cols.dtype == np.int64  # as Block documents


def test_no_segments_and_a_foreign_obstacle() -> None:
    for obstacle in (BOX, CYL):
        od = segment_obstacle_distance(np.zeros((0, 3)), np.zeros((0, 3)), obstacle)
        assert od.distance.shape == (0,) and od.t.shape == (0,) and od.normal.shape == (0, 3)
        assert od.distance.dtype == od.t.dtype == od.normal.dtype == np.float64
    with pytest.raises(InputError, match=r"^obstacle: expected a Box or a Cylinder, got str$"):
        segment_obstacle_distance(np.zeros(3), np.ones(3), "box")  # type: ignore[arg-type]


def test_invalid_obstacles_are_refused_word_for_word() -> None:
    with pytest.raises(InputError, match=r"^box: every size must be > 0 m, got \(1, 0, 1\)$"):
        Box((0, 0, 0), (1, 0, 1))
    with pytest.raises(
        InputError, match=r"^box: center and size need 3 finite numbers each, got \(0, nan, 0\), \(1, 1, 1\)$"
    ):
        Box((0, float("nan"), 0), (1, 1, 1))
    with pytest.raises(InputError, match=r"^box: center and size need 3 finite numbers each"):
        Box((0, 0), (1, 1, 1))  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"^box: center and size need 3 finite numbers each"):
        Box((0, 0, 0), (1, 1, 1, 1))  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"^cylinder: needs radius > 0 and z_hi > z_lo, got -1.0, 0.0..1.0$"):
        Cylinder((0, 0), -1.0, 0.0, 1.0)
    with pytest.raises(InputError, match=r"^cylinder: needs radius > 0 and z_hi > z_lo, got 0.0, 0.0..1.0$"):
        Cylinder((0, 0), 0.0, 0.0, 1.0)
    with pytest.raises(InputError, match=r"^cylinder: needs radius > 0 and z_hi > z_lo, got 1.0, 1.0..1.0$"):
        Cylinder((0, 0), 1.0, 1.0, 1.0)
    with pytest.raises(
        InputError, match=r"^cylinder: center needs 2 finite numbers, radius and heights finite, got \(0, inf"
    ):
        Cylinder((0, float("inf")), 1.0, 0.0, 1.0)
    with pytest.raises(InputError, match=r"^cylinder: center needs 2 finite numbers"):
        Cylinder((0, 0, 0), 1.0, 0.0, 1.0)  # type: ignore[arg-type]
    Box((0, 0, 0), (1e-9, 1e-9, 1e-9))  # any positive size is a box
    Cylinder((0, 0), 1e-9, 0.0, 1e-9)


@pytest.mark.parametrize(
    ("a", "b", "obstacle"),
    [
        ([-3.0, 0.5, 0.5], [3.0, 0.5, 0.5], BOX),  # in the plane of the +y face: 0/0 and x/0 crossings
        ([-3.0, 2.0, 0.25], [-2.0, 2.0, 0.25], BOX),  # parallel to two faces
        ([0.0, 0.0, 0.5], [0.5, 0.2, 0.5], BOX),  # inside: d = 0
        ([1.0, 0.0, 0.5 + 1e-170], [1.0, 0.0, 0.5 + 1e-170], BOX),  # on a face: d = 0
        ([1.0 + 1e-170, 0.0, 0.5], [1.0 + 1e-170, 0.3, 0.5], BOX),  # 1e-170 m off a face: d^2 underflows
        ([3.0, 0.2, 0.5], [3.0 + 1e-170, 0.2, 0.5 - 1e-170], BOX),  # a point: |b - a|^2 underflows
        ([-2.0, 0.0, 0.0], [2.0, 0.0, 0.0], CYL),  # in the bottom's plane, across it
        ([-2.0, 0.3, 2.0], [2.0, 0.3, 2.0], CYL),  # horizontal, over the top
        ([0.5, 0.0, -1.0], [0.5, 0.0, 2.0], CYL),  # vertical on the side surface: A = 0, disc = 0
        ([1.0, 1.0, -1.0], [1.0, 1.0, 2.0], CYL),  # vertical beside it
        ([0.0, 0.0, 0.5], [0.1, 0.1, 0.6], CYL),  # inside: d = 0
        ([0.5 + 1e-170, 0.0, 0.5], [0.5 + 1e-170, 0.0, 0.7], CYL),  # 1e-170 m off the side
        ([2.0, 0.0, 0.5], [2.0 + 1e-170, 1e-170, 0.5], CYL),  # a point
        # solids 1e-160 m across (any size > 0 is valid), where squares underflow:
        ([3e-170, 0.0, 0.0], [3e-170, 0.0, 0.0], Box((0.0, 0.0, 0.0), (2e-170,) * 3)),  # d^2 = 0, d > 0
        ([1e-155, 0.0, 0.0], [1e-155 + 1e-165, 0.0, 0.0], Box((0.0, 0.0, 0.0), (1e-160,) * 3)),  # |w|^2 = 0
        ([3e-170, 0.0, 0.5], [3e-170, 0.0, 0.5], Cylinder((0.0, 0.0), 2e-170, 0.0, 1.0)),
        ([1e-155, 0.0, 0.5], [1e-155 + 1e-165, 0.0, 0.5], Cylinder((0.0, 0.0), 1e-160, 0.0, 1.0)),
    ],
)
def test_degenerate_segments_warn_nothing(a, b, obstacle) -> None:
    """Segments in or parallel to face planes, along the cylinder's surface, inside the
    solid, at a gap whose square underflows, and points: no floating-point warning, the
    independent distance, and a unit normal or (where d = 0) a zero one."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        od = segment_obstacle_distance(a, b, obstacle)
    want, _, _ = segment_minimum(a, b, obstacle)
    assert od.distance[0] == pytest.approx(want, abs=1e-12)
    norm = np.linalg.norm(od.normal[0])
    assert norm == 0.0 if od.distance[0] == 0.0 else norm == pytest.approx(1.0, abs=1e-12)


def _aabb_gap(a: np.ndarray, b: np.ndarray, obstacle: Box | Cylinder) -> float:
    lo, hi = obstacle.aabb()
    gap = np.maximum(0.0, np.maximum(lo - np.maximum(a, b), np.minimum(a, b) - hi))
    return float(np.sqrt(gap @ gap))


def test_the_broad_phase_keeps_pairs_just_inside_the_threshold() -> None:
    """A segment parallel to a box face at a gap G (its distance and its bounds' gap, both
    G) is kept for a threshold G + 1e-10, with another joint 100 m away; a one-actuator
    robot gets its pair like any other."""
    box = Box((0.0, 0.0, 0.5), (2.0, 1.0, 1.0))  # the face y = 0.5
    positions = np.array([[-0.5, 0.8, 0.5], [0.5, 0.8, 0.5], [100.0, 0.0, 0.0]])
    edges = np.array([[0, 1], [1, 2]])
    gap = segment_obstacle_distance(positions[0], positions[1], box).distance[0]
    assert gap == pytest.approx(0.3, abs=1e-15)
    got = candidate_obstacle_pairs(positions, edges, (box,), gap + 1e-10)
    assert [0, 0] in got.tolist()
    one = candidate_obstacle_pairs(positions, edges[:1], (box,), 1.0)
    assert one.tolist() == [[0, 0]]


def test_the_broad_phase_keeps_a_near_pair_whose_bounds_gap_rounds_above_the_threshold() -> None:
    """2000 km from the origin the bounds' gap, computed from rounded coordinates, can come
    out above the segment's distance (it is a lower bound of it only in exact arithmetic):
    with the threshold between the two, the pair is closer than the threshold and must be
    kept. Such pairs are found among seeded random axis-parallel segments."""
    rng = np.random.default_rng(0)
    far = np.array([1e6, -2e6, 0.0])
    found = 0
    for _ in range(400):
        box = Box(tuple(far + rng.normal(size=3)), tuple(rng.uniform(0.2, 2.0, 3)))
        lo, hi = box.aabb()
        a = 0.5 * (lo + hi) + 2.0 * rng.normal(size=3)
        b = a.copy()
        b[rng.integers(0, 3)] += rng.normal()
        d = segment_obstacle_distance(a, b, box).distance[0]
        g = _aabb_gap(a, b, box)
        if not (d > 0 and g > d):
            continue
        found += 1
        pairs = candidate_obstacle_pairs(np.array([a, b]), np.array([[0, 1]]), (box,), 0.5 * (d + g))
        assert pairs.tolist() == [[0, 0]], (a, b, box, d, g)
    assert found >= 5


def test_the_block_keeps_values_strictly_below_within_for_any_diameter() -> None:
    """A segment 1 m from a box face (exactly: dyadic coordinates): with diameter 0.5 its
    value is 0.75, kept for within above it and not at it ("g < within"); with diameters
    0 and 1.5 its row is kept whenever its value is below within."""
    box = Box((0.0, 0.0, 0.5), (2.0, 1.0, 1.0))
    positions = np.array([[-0.5, 1.5, 0.5], [0.5, 1.5, 0.5]])
    edges = np.array([[0, 1]])
    for diameter, within, rows in ((0.5, 0.75, 0), (0.5, 0.75 + 1e-12, 1), (0.0, 1.0 + 1e-12, 1), (1.5, 0.3, 1)):
        blk = obstacle_block(positions, edges, (box,), diameter, within)
        assert blk.values.shape == (rows,), (diameter, within)
        if rows:
            assert blk.values[0] == 1.0 - 0.5 * diameter
        assert blk.members.dtype == np.int64 and blk.cols.dtype == np.int64


@pytest.mark.parametrize("length", [0.2, 0.6, 0.95])
def test_short_segments_beside_a_cylinder_reach_their_closest_approach_to_the_axis(length: float) -> None:
    """Horizontal segments shorter than 1 m beside the cylinder's side (at mid-height and in
    the planes of its caps), across the line to its axis: the distance is the axis
    distance at the closest approach (by hand: the perpendicular from the axis), minus the
    radius, at the parameter of that approach."""
    cyl = Cylinder((0.3, -0.4), 0.5, 0.0, 1.0)
    for ang, z in zip(np.linspace(0.0, 2 * np.pi, 13)[:-1], [0.5, 0.0, 1.0] * 4, strict=True):
        out = np.array([np.cos(ang), np.sin(ang), 0.0])
        along = np.array([-np.sin(ang), np.cos(ang), 0.0])
        foot = np.array([0.3, -0.4, z]) + 0.8 * out  # 0.3 m outside the side, at mid-height or a cap's
        a = foot - 0.3 * length * along
        b = foot + 0.7 * length * along
        od = segment_obstacle_distance(a, b, cyl)
        assert od.distance[0] == pytest.approx(0.3, abs=1e-12)
        assert od.t[0] == pytest.approx(0.3, abs=1e-9)
        np.testing.assert_allclose(od.normal[0], out, rtol=0, atol=1e-9)


@pytest.mark.parametrize("gap", [0.37, 130.3, 9870.1])
def test_a_flat_stretch_takes_its_middle_far_from_the_solid(gap: float) -> None:
    """Segments parallel to a yawed box's face, or to a cylinder's axis, about ``gap`` m
    from it (up to 10 km, where the computed distances along the stretch differ by
    round-off), at seeded random yaws and offsets: the parameter is still the middle of
    the stretch beside the face, found by hand."""
    rng = np.random.default_rng(int(gap))
    for _ in range(20):
        yaw, g = float(rng.uniform(-np.pi, np.pi)), gap * float(rng.uniform(0.9, 1.1))
        centre = rng.normal(size=3)
        box = Box(tuple(centre), (2.0, 1.0, 1.0), yaw)
        along = np.array([math.cos(yaw), math.sin(yaw), 0.0])  # the box's local x axis
        side = np.array([-math.sin(yaw), math.cos(yaw), 0.0])  # its local y axis
        foot = centre + (0.5 + g) * side
        a, b = foot - 3.0 * along, foot + 0.5 * along  # beside the face for local x in [-1, 0.5]
        od = segment_obstacle_distance(a, b, box)
        assert od.distance[0] == pytest.approx(g, rel=1e-12)
        assert od.t[0] == pytest.approx(0.5 * (2.0 / 3.5 + 1.0), abs=1e-9)
        cyl = Cylinder(tuple(centre[:2]), 0.5, centre[2], centre[2] + 1.0)
        ang = rng.uniform(0, 2 * np.pi)
        a = np.array([*(centre[:2] + (0.5 + g) * np.array([np.cos(ang), np.sin(ang)])), centre[2] - 1.0])
        od = segment_obstacle_distance(a, a + np.array([0.0, 0.0, 1.5]), cyl)  # beside for z in [0, 0.5] up
        assert od.distance[0] == pytest.approx(g, rel=1e-12)
        assert od.t[0] == pytest.approx(0.5 * (1.0 / 1.5 + 1.0), abs=1e-9)


@pytest.mark.parametrize("t_star", [1e-6, 3e-7])
def test_a_unique_minimum_next_to_a_segment_end_is_found_exactly(t_star: float) -> None:
    """A horizontal segment (its z breakpoints are infinite) passing a box's vertical edge
    1 m away, closest at a parameter t* of 1e-6 or less: the end t = 0 is then within
    5e-13 m of the minimum, but the minimum is unique (strictly convex), so t is t* and
    the distance is the minimum itself, not the end's."""
    box = Box((0.0, 0.0, 0.5), (2.0, 2.0, 1.0))  # the vertical edge x = y = 1
    out = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    along = np.array([-1.0, 1.0, 0.0]) / np.sqrt(2.0)
    foot = np.array([1.0, 1.0, 0.5]) + out  # 1 m from the edge
    a = foot - t_star * along
    od = segment_obstacle_distance(a, a + along, box)
    assert od.t[0] == pytest.approx(t_star, abs=1e-12)
    assert od.distance[0] == pytest.approx(1.0, abs=1e-15)


def test_integer_end_points_give_the_float_end_points_results_bit_for_bit() -> None:
    """Endpoints given as integers (metres on a grid) are the same points as their float
    copies: every output is identical."""
    rng = np.random.default_rng(31)
    a = rng.integers(-3, 4, size=(30, 3))
    b = rng.integers(-3, 4, size=(30, 3))
    for obstacle in (Box((0.25, -0.5, 0.5), (1.5, 1.0, 1.0), 0.3), Cylinder((0.5, 0.25), 0.75, 0.0, 1.5)):
        ints = segment_obstacle_distance(a, b, obstacle)
        floats = segment_obstacle_distance(a.astype(float), b.astype(float), obstacle)
        for field in ("distance", "t", "normal"):
            np.testing.assert_array_equal(getattr(ints, field), getattr(floats, field))
