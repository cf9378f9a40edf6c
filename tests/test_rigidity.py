"""Rigidity analysis against the paper's Fig. 2, an exact oracle (PyRigi) and the dense path."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

import larkit.rigidity as rig
from conftest import random_framework
from larkit.kinematics import rigid_motion_contacts, rigidity_matrix
from larkit.model import ActuatorLimits, Robot
from larkit.robots import get_robot


@pytest.mark.parametrize(
    ("name", "inf_rigid", "minimal", "flexes", "stresses", "generic"),
    [
        ("fig2-nonrigid", False, False, 1, 0, False),  # (i) moves without changing lengths
        ("fig2-minimal", True, True, 0, 0, True),  # (ii) minimally infinitesimally rigid
        ("fig2-degenerate", False, False, 1, 1, True),  # (iii) same graph: rigid, not infinitesimally
        ("fig2-overbraced", True, False, 0, 1, True),  # (iv) one redundant actuator
        ("tetrahedron", True, True, 0, 0, True),
        ("octahedron", True, True, 0, 0, True),
        ("braced-cube", True, True, 0, 0, True),
        ("pyramid34", True, False, 0, 12, True),
    ],
)
def test_classification_as_the_paper_says(name, inf_rigid, minimal, flexes, stresses, generic) -> None:
    r = rig.analyse(get_robot(name))
    assert r.infinitesimally_rigid is inf_rigid
    assert r.minimally_rigid is minimal
    assert r.n_flexes == flexes
    assert r.n_self_stresses == stresses
    assert r.generically_rigid is generic
    assert r.controllable is inf_rigid  # Prop. 2


def test_pyramid34_is_the_papers_robot() -> None:
    robot = get_robot("pyramid34")
    assert (robot.n_vertices, robot.n_edges) == (34, 108)
    r = rig.analyse(robot)
    assert r.rank == 96 and r.n_redundant_actuators == 12
    assert robot.positions[:, 2].min() == 0.0


def test_fig2_degenerate_flex_is_out_of_plane_motion_of_the_flat_apex() -> None:
    robot = get_robot("fig2-degenerate")
    F = rig.flexes(robot.positions, robot.edges)
    assert F.shape[1] == 1
    # Up to rigid motion, the flex is the vertical motion of vertex 3 (the apex lying in
    # the triangle's plane): that velocity lies in span(F, trivial motions).
    apex_up = np.zeros(3 * robot.n_vertices)
    apex_up[3 * 3 + 2] = 1.0
    basis = np.hstack([F, rig.trivial_motions(robot.positions)])
    residual = apex_up - basis @ np.linalg.lstsq(basis, apex_up, rcond=None)[0]
    assert np.linalg.norm(residual) < 1e-9


def test_flexes_and_stresses_are_what_they_claim(catalogue_robot) -> None:
    R = rigidity_matrix(catalogue_robot.positions, catalogue_robot.edges, dense=True)
    F = rig.flexes(catalogue_robot.positions, catalogue_robot.edges)
    S = rig.self_stresses(catalogue_robot.positions, catalogue_robot.edges)
    T = rig.trivial_motions(catalogue_robot.positions)
    assert np.abs(R @ F).max(initial=0) < 1e-9
    assert np.abs(T.T @ F).max(initial=0) < 1e-9
    assert np.abs(R.T @ S).max(initial=0) < 1e-9
    np.testing.assert_allclose(F.T @ F, np.eye(F.shape[1]), atol=1e-9)
    np.testing.assert_allclose(S.T @ S, np.eye(S.shape[1]), atol=1e-9)
    r = rig.analyse(catalogue_robot, generic=False)
    assert (F.shape[1], S.shape[1]) == (r.n_flexes, r.n_self_stresses)
    # Rank-nullity: 3n = rank + flexes + 6 trivial; m = rank + stresses.
    assert 3 * catalogue_robot.n_vertices == r.rank + r.n_flexes + 6
    assert catalogue_robot.n_edges == r.rank + r.n_self_stresses


def _exact_rank(positions: np.ndarray, edges: np.ndarray) -> int:
    """Rank of the unscaled rigidity matrix over the rationals (Gaussian elimination)."""
    n = len(positions)
    rows = []
    for i, j in edges:
        row = [Fraction(0)] * (3 * n)
        for c in range(3):
            d = Fraction(int(positions[i, c]) - int(positions[j, c]))
            row[3 * i + c] = d
            row[3 * j + c] = -d
        rows.append(row)
    rank, col = 0, 0
    while rank < len(rows) and col < 3 * n:
        pivot = next((r for r in range(rank, len(rows)) if rows[r][col] != 0), None)
        if pivot is None:
            col += 1
            continue
        rows[rank], rows[pivot] = rows[pivot], rows[rank]
        for r in range(len(rows)):
            if r != rank and rows[r][col] != 0:
                f = rows[r][col] / rows[rank][col]
                rows[r] = [a - f * b for a, b in zip(rows[r], rows[rank], strict=True)]
        rank += 1
        col += 1
    return rank


@pytest.mark.parametrize("seed", range(12))
def test_rank_matches_exact_rational_rank_on_integer_frameworks(seed: int) -> None:
    # Small integer coordinates make degenerate (non-generic) configurations common,
    # which is where a floating-point rank decision can go wrong.
    rng = np.random.default_rng(seed)
    while True:  # redraw until no vertex is left isolated by zero-length edges
        n = int(rng.integers(4, 9))
        robot = random_framework(rng, n, density=float(rng.uniform(0.4, 0.9)))
        pos = rng.integers(-2, 3, size=(n, 3)).astype(float)
        keep = np.linalg.norm(pos[robot.edges[:, 0]] - pos[robot.edges[:, 1]], axis=1) > 0
        if keep.sum() >= 2 and len(np.unique(robot.edges[keep])) == n:
            break
    edges = robot.edges[keep]
    R = rigidity_matrix(pos, edges)
    assert rig.rank(R) == _exact_rank(pos, edges)


def test_pyrigi_agrees_on_small_frameworks() -> None:
    pyrigi = pytest.importorskip("pyrigi")
    for name in ["fig2-nonrigid", "fig2-minimal", "fig2-overbraced", "octahedron", "braced-cube"]:
        robot = get_robot(name)
        g = pyrigi.Graph([tuple(map(int, e)) for e in robot.edges])
        fw = pyrigi.Framework(g, {i: list(map(float, p)) for i, p in enumerate(robot.positions)})
        ours = rig.analyse(robot, generic=False)
        assert fw.is_inf_rigid(numerical=True) is ours.infinitesimally_rigid, name
        assert fw.is_min_inf_rigid(numerical=True) is ours.minimally_rigid, name
        assert fw.rigidity_matrix_rank(numerical=True) == ours.rank, name


def test_sparse_path_agrees_with_dense(monkeypatch: pytest.MonkeyPatch) -> None:
    robot = get_robot("octet-3x2x2")
    dense = rig.analyse(robot, generic=False)
    F_dense = rig.flexes(robot.positions, robot.edges)
    monkeypatch.setattr(rig, "DENSE_LIMIT", 10)
    sparse = rig.analyse(robot, generic=False)
    assert (sparse.rank, sparse.n_flexes, sparse.n_self_stresses) == (dense.rank, dense.n_flexes, dense.n_self_stresses)
    assert sparse.sigma_min == pytest.approx(dense.sigma_min, rel=1e-6)
    # A flexible one: drop every actuator at one corner vertex but two.
    corner = 0
    incident = np.flatnonzero((robot.edges == corner).any(axis=1))
    flexible = Robot("flexible", robot.positions, np.delete(robot.edges, incident[2:], axis=0), robot.limits)
    monkeypatch.setattr(rig, "DENSE_LIMIT", 10_000)
    d = rig.analyse(flexible, generic=False)
    monkeypatch.setattr(rig, "DENSE_LIMIT", 10)
    s = rig.analyse(flexible, generic=False)
    assert d.n_flexes == s.n_flexes == 1
    assert F_dense.shape[1] == 0


def test_small_vertex_counts() -> None:
    lim = ActuatorLimits(0.1, 5.0, 0.0)
    two = Robot("bar", np.array([[0.0, 0, 0], [1, 0, 0]]), np.array([[0, 1]]), lim)
    tri = Robot("triangle", np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1], [1, 2], [0, 2]]), lim)
    line = Robot("line", np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]), np.array([[0, 1], [1, 2], [0, 2]]), lim)
    assert rig.analyse(two).infinitesimally_rigid and rig.analyse(two).minimally_rigid
    assert rig.analyse(tri).infinitesimally_rigid and rig.analyse(tri).minimally_rigid
    # Three collinear points: the middle one can move sideways to first order.
    assert not rig.analyse(line, generic=False).infinitesimally_rigid


def test_controllability_prop1_and_prop2() -> None:
    minimal = get_robot("fig2-minimal")
    verts, coords = rigid_motion_contacts(minimal.positions)
    c = rig.controllability(minimal, verts, coords)
    assert c.controllable and c.holds_rigid_motion and c.exact_contacts and c.independent_rates
    assert c.n_coordinated == 0
    over = get_robot("fig2-overbraced")
    c = rig.controllability(over, *rigid_motion_contacts(over.positions))
    assert c.controllable and c.exact_contacts and not c.independent_rates and c.n_coordinated == 1
    # Holding one vertex only leaves rotations free.
    c = rig.controllability(minimal, [0], "xyz")
    assert c.controllable and not c.holds_rigid_motion
    flex = get_robot("fig2-nonrigid")
    assert not rig.controllability(flex, *rigid_motion_contacts(flex.positions)).controllable
