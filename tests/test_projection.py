"""Outer mesh and closest-point projection (eq. 21) against independent references."""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

from larkit.errors import InputError
from larkit.morphing.outer_mesh import is_closed_manifold, outer_mesh
from larkit.morphing.projection import (
    B_matrix,
    barycentric_matrix,
    closest_points,
    closest_points_on_triangles,
)
from larkit.robots import get_robot


def ericson(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, float]:
    """Scalar closest point on a triangle by Voronoi regions (Ericson, Real-Time Collision
    Detection, 5.1.5): an independent formulation from the library's."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = ab @ ap, ac @ ap
    if d1 <= 0 and d2 <= 0:
        w = np.array([1.0, 0, 0])
    else:
        bp = p - b
        d3, d4 = ab @ bp, ac @ bp
        cp = p - c
        d5, d6 = ab @ cp, ac @ cp
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if d3 >= 0 and d4 <= d3:
            w = np.array([0.0, 1, 0])
        elif vc <= 0 and d1 >= 0 and d3 <= 0:
            t = d1 / (d1 - d3)
            w = np.array([1 - t, t, 0])
        elif d6 >= 0 and d5 <= d6:
            w = np.array([0.0, 0, 1])
        elif vb <= 0 and d2 >= 0 and d6 <= 0:
            t = d2 / (d2 - d6)
            w = np.array([1 - t, 0, t])
        elif va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
            t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            w = np.array([0, 1 - t, t])
        else:
            den = 1.0 / (va + vb + vc)
            v, ww = vb * den, vc * den
            w = np.array([1 - v - ww, v, ww])
    x = w[0] * a + w[1] * b + w[2] * c
    return w, float((p - x) @ (p - x))


@functools.lru_cache(maxsize=8)
def _loop_cached(case: int) -> tuple[np.ndarray, np.ndarray]:
    _, pos, faces = _random_meshes()[case]
    q = _queries(pos, case)
    return q, loop_reference(q, pos, faces)


def loop_reference(q: np.ndarray, pos: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The paper's naive loop: every point against every face, squared distances ``(k,)``."""
    out = np.empty(len(q))
    for i, p in enumerate(q):
        out[i] = min(ericson(p, *pos[f])[1] for f in faces)
    return out


TRI = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])


@pytest.mark.parametrize(
    ("p", "bary", "sqdist"),
    [
        ([0.25, 0.25, 1.0], [0.5, 0.25, 0.25], 1.0),  # over the interior
        ([0.5, -1.0, 0.5], [0.5, 0.5, 0.0], 1.25),  # beside edge ab
        ([1.0, 1.0, 0.0], [0.0, 0.5, 0.5], 0.5),  # beside edge bc
        ([-1.0, -1.0, 0.0], [1.0, 0.0, 0.0], 2.0),  # vertex a
        ([2.0, -0.5, 0.0], [0.0, 1.0, 0.0], 1.25),  # vertex b
        ([0.0, 3.0, -2.0], [0.0, 0.0, 1.0], 8.0),  # vertex c
        ([0.2, 0.3, 0.0], [0.5, 0.2, 0.3], 0.0),  # on the face
    ],
)
def test_hand_cases(p: list[float], bary: list[float], sqdist: float) -> None:
    b, s = closest_points_on_triangles(np.array(p), TRI[0], TRI[1], TRI[2])
    assert np.allclose(b, bary, atol=1e-15)
    assert s == pytest.approx(sqdist, abs=1e-15)
    pr = closest_points(np.array([p]), TRI, np.array([[0, 1, 2]]))
    assert np.allclose(pr.bary[0], bary, atol=1e-15)
    assert pr.sqdist[0] == pytest.approx(sqdist, abs=1e-15)


def test_degenerate_triangles_give_segment_distances_not_nan() -> None:
    a, b, c = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([2.0, 0, 0])  # collinear
    for p, want in (([1.5, 1.0, 0.0], 1.0), ([3.0, 0.0, 0.0], 1.0), ([-1.0, 0.0, 2.0], 5.0)):
        w, s = closest_points_on_triangles(np.array(p), a, b, c)
        assert np.all(np.isfinite(w)) and s == pytest.approx(want)
        assert np.allclose(w @ np.array([a, b, c]) - p, -np.array(p) + (w @ np.array([a, b, c])))
    w, s = closest_points_on_triangles(np.array([0.0, 1, 0]), a, a, a)  # a point-triangle
    assert np.allclose(w.sum(), 1.0) and s == pytest.approx(1.0)


def test_vectorised_kernel_matches_ericson_on_random_triangles() -> None:
    rng = np.random.default_rng(0)
    p, a, b, c = (rng.normal(size=(2000, 3)) for _ in range(4))
    w, s = closest_points_on_triangles(p, a, b, c)
    ref = np.array([ericson(p[i], a[i], b[i], c[i])[1] for i in range(len(p))])
    assert np.allclose(s, ref, rtol=1e-9, atol=1e-12)
    assert np.all(w >= -1e-12) and np.allclose(w.sum(axis=1), 1.0)


def _random_meshes() -> list[tuple[str, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(5)
    hull_pts = rng.normal(size=(40, 3))
    hull = outer_mesh(hull_pts)
    sphere = trimesh.creation.icosphere(subdivisions=2)
    bumpy = np.asarray(sphere.vertices) * (1 + 0.3 * rng.random((len(sphere.vertices), 1)))  # non-convex
    return [
        ("hull", hull_pts, np.asarray(hull.faces)),
        ("bumpy", bumpy, np.asarray(sphere.faces)),
        ("pyramid34", get_robot("pyramid34").positions, np.asarray(outer_mesh(get_robot("pyramid34").positions).faces)),
    ]


def _queries(pos: np.ndarray, case: int) -> np.ndarray:
    rng = np.random.default_rng(10 + case)
    scale = np.ptp(pos, axis=0).max()
    return np.vstack(
        [
            rng.normal(size=(150, 3)) * scale * 0.4 + pos.mean(axis=0),  # inside and around
            rng.normal(size=(30, 3)) * scale * 3.0,  # far away
            pos[rng.integers(0, len(pos), 20)],  # exactly on vertices
        ]
    )


@pytest.mark.parametrize("method", ["brute", "prune", "grid", "auto"])
@pytest.mark.parametrize("case", range(3))
def test_projection_matches_the_naive_loop(method: str, case: int) -> None:
    name, pos, faces = _random_meshes()[case]
    scale = np.ptp(pos, axis=0).max()
    q, ref = _loop_cached(case)
    pr = closest_points(q, pos, faces, method=method)
    assert np.allclose(pr.sqdist, ref, rtol=1e-9, atol=1e-12 * scale**2), name
    tri = pos[faces[pr.face]]
    assert np.allclose(np.einsum("ij,ijk->ik", pr.bary, tri), pr.points)
    assert np.allclose(np.sum((q - pr.points) ** 2, axis=1), pr.sqdist, atol=1e-12 * scale**2)
    assert np.all(pr.bary >= 0) and np.allclose(pr.bary.sum(axis=1), 1.0)


def test_grid_and_brute_agree_on_a_large_mesh() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=3)  # 1,280 faces
    rng = np.random.default_rng(2)
    u = rng.normal(size=(2000, 3))
    q = u / np.linalg.norm(u, axis=1)[:, None] * (1 + 0.1 * rng.normal(size=(2000, 1)))
    g = closest_points(q, sphere.vertices, sphere.faces, method="grid")
    b = closest_points(q, sphere.vertices, sphere.faces, method="brute")
    assert np.allclose(g.sqdist, b.sqdist, rtol=1e-12, atol=1e-15)
    assert np.allclose(g.points, b.points, atol=1e-12)


def test_B_maps_the_state_to_the_closest_points() -> None:
    robot = get_robot("pyramid34")
    mesh = outer_mesh(robot.positions)
    q = np.random.default_rng(3).normal(size=(300, 3)) + robot.positions.mean(axis=0)
    pr = closest_points(q, robot.positions, mesh.faces)
    B = B_matrix(mesh.faces, pr, robot.n_vertices)
    assert B.shape == (3 * len(q), 3 * robot.n_vertices)
    assert np.allclose(B @ robot.positions.reshape(-1), pr.points.reshape(-1))
    Bv = barycentric_matrix(mesh.faces, pr, robot.n_vertices)
    assert np.allclose(Bv @ robot.positions, pr.points)
    assert np.allclose(np.asarray(Bv.sum(axis=1)).ravel(), 1.0)
    # only outer vertices carry weight
    inner = np.setdiff1d(np.arange(robot.n_vertices), mesh.vertices)
    assert np.all(np.asarray(abs(Bv).sum(axis=0)).ravel()[inner] == 0)


def test_bad_method_and_empty_mesh() -> None:
    with pytest.raises(InputError, match="method"):
        closest_points(np.zeros((1, 3)), TRI, np.array([[0, 1, 2]]), method="fast")
    with pytest.raises(InputError, match="no faces"):
        closest_points(np.zeros((1, 3)), TRI, np.zeros((0, 3), dtype=int))


# --- outer mesh -------------------------------------------------------------------------


def _signed_volume(pos: np.ndarray, faces: np.ndarray) -> float:
    p = pos[faces]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def test_outer_mesh_of_a_grid_keeps_face_and_edge_vertices() -> None:
    g = np.array(list(itertools.product(range(3), repeat=3)), float)  # 27 points, one inside
    m = outer_mesh(g)
    assert len(m.vertices) == 26 and 13 not in m.vertices  # (1, 1, 1) is the interior point
    assert is_closed_manifold(m.faces)
    assert _signed_volume(g, np.asarray(m.faces)) == pytest.approx(8.0)  # outward, closed
    assert m.n_faces == 2 * 26 - 4  # Euler: a closed triangulated sphere with v vertices


@pytest.mark.parametrize("name", ["pyramid34", "octet-2x2x2", "braced-cube", "tetrahedron"])
def test_outer_mesh_of_built_in_robots(name: str) -> None:
    robot = get_robot(name)
    m = outer_mesh(robot.positions)
    hull = trimesh.convex.convex_hull(robot.positions)
    assert is_closed_manifold(m.faces)
    assert _signed_volume(robot.positions, np.asarray(m.faces)) == pytest.approx(hull.volume)
    # every vertex on the hull boundary is an outer vertex, none inside
    H = ConvexHull(robot.positions)
    slack = np.max(robot.positions @ H.equations[:, :3].T + H.equations[:, 3], axis=1)
    on_boundary = np.flatnonzero(np.abs(slack) < 1e-9)
    assert np.array_equal(np.asarray(m.vertices), on_boundary)
    assert m.n_faces == 2 * len(m.vertices) - 4


def test_outer_mesh_of_a_flat_robot_is_an_input_error() -> None:
    flat = np.c_[np.random.default_rng(0).normal(size=(8, 2)), np.zeros(8)]
    with pytest.raises(InputError, match="no volume"):
        outer_mesh(flat)


def test_coincident_robot_vertices_and_collapsed_faces_give_no_nan() -> None:
    g = np.array(list(itertools.product(range(3), repeat=3)), float)
    pos = np.vstack([g, g[[0, 5, 26]]])  # three vertices duplicated
    m = outer_mesh(pos)
    assert is_closed_manifold(m.faces) and len(m.vertices) == 26
    q = np.random.default_rng(0).normal(size=(100, 3)) + 1.0
    moved = pos.copy()
    moved[1] = 0.5 * (moved[0] + moved[2])  # faces through vertices 0, 1, 2 become segments
    for p in (pos, moved):
        pr = closest_points(q, p, m.faces)
        assert np.all(np.isfinite(pr.sqdist)) and np.all(np.isfinite(pr.bary))
        assert np.allclose(pr.sqdist, loop_reference(q, p, np.asarray(m.faces)), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_grid_equals_brute_on_a_lattice_hull(seed: int) -> None:
    """The grid path's per-point pruning (a prefix of each cell's sorted list) keeps the exact
    nearest face: same faces as the brute force wherever the nearest face is unique."""
    from larkit.morphing.projection import _brute, _Faces, _grid
    from larkit.morphing.targets import load_target, place_target

    robot = get_robot("octet-3x3x2")
    mesh = outer_mesh(robot.positions)
    rng = np.random.default_rng(seed)
    pos = robot.positions + 0.05 * rng.normal(size=robot.positions.shape)
    q = place_target(load_target("cube", n_points=3000, seed=seed), pos)
    q = np.concatenate([q, pos[mesh.faces[:50, 0]], 0.5 * (pos[mesh.faces[:50, 0]] + pos[mesh.faces[:50, 1]])])
    tri = pos[mesh.faces]
    origin = tri.reshape(-1, 3).mean(axis=0)
    fd = _Faces(tri - origin)
    g = _grid(q - origin, tri - origin, fd)
    b = _brute(q - origin, fd)
    d_all = fd.sqdist_all(q - origin)
    two = np.sort(d_all, axis=1)[:, :2]
    unique = two[:, 1] - two[:, 0] > 1e-9 * (1 + two[:, 1])
    assert unique.mean() > 0.5
    np.testing.assert_array_equal(g[unique], b[unique])
    np.testing.assert_allclose(d_all[np.arange(len(q)), g], two[:, 0], rtol=0, atol=1e-12)
