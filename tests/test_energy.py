"""Energy of eq. 18-22: spring matrix, gradient against finite differences, step bound, metrics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from larkit.errors import InputError
from larkit.kinematics import lengths
from larkit.morphing.energy import (
    descent_direction,
    energy,
    energy_from_projection,
    gershgorin_bound,
    gershgorin_rows,
    spring_matrix,
)
from larkit.morphing.metrics import shape_distances, surface_samples
from larkit.morphing.outer_mesh import outer_mesh
from larkit.morphing.projection import B_matrix, barycentric_matrix, closest_points
from larkit.robots import get_robot


def _setup(seed: int = 0, k: int = 400, kappa: float = 0.3):
    robot = get_robot("pyramid34")
    mesh = outer_mesh(robot.positions)
    rng = np.random.default_rng(seed)
    x = robot.positions + 0.05 * rng.normal(size=robot.positions.shape)
    q = rng.normal(size=(k, 3)) * 1.2 + robot.positions.mean(axis=0)
    S = spring_matrix(robot.edges, robot.n_vertices, kappa)
    return robot, mesh, x, q, S


def test_spring_term_is_kappa_times_sum_of_squared_lengths() -> None:
    robot = get_robot("pyramid34")
    x = robot.positions + np.random.default_rng(1).normal(size=robot.positions.shape) * 0.1
    for kappa in (0.0, 0.25, 2.0):
        S = spring_matrix(robot.edges, robot.n_vertices, kappa)
        assert S.shape == (3 * robot.n_edges, 3 * robot.n_vertices)
        s = S @ x.reshape(-1)
        assert s @ s == pytest.approx(kappa * np.sum(lengths(x, robot.edges) ** 2), rel=1e-13)
        # translations cost nothing (rows of the incidence matrix sum to zero)
        assert np.allclose(S @ np.tile([1.0, -2.0, 0.5], robot.n_vertices), 0.0)
    with pytest.raises(InputError, match="kappa"):
        spring_matrix(robot.edges, robot.n_vertices, -1.0)


def test_gradient_for_fixed_B_matches_finite_differences() -> None:
    robot, mesh, x, q, S = _setup()
    pr = closest_points(q, x, mesh.faces)
    B = B_matrix(mesh.faces, pr, robot.n_vertices)
    x0 = x.reshape(-1)
    g = energy(x0, B, q, S).gradient
    h = 1e-6
    fd = np.empty_like(x0)
    for i in range(len(x0)):  # central differences, one coordinate at a time
        e = np.zeros_like(x0)
        e[i] = h
        fd[i] = (energy(x0 + e, B, q, S).total - energy(x0 - e, B, q, S).total) / (2 * h)
    assert np.allclose(g, fd, rtol=1e-6, atol=1e-6 * np.abs(g).max())


def test_gradient_is_that_of_the_true_distance_energy_eq19() -> None:
    # E(x) = sum_i d^2(q_i, phi(x)) + ||S x||^2 with the projection redone at every x:
    # its gradient equals 2 B^T (B x - q) + 2 S^T S x (envelope theorem), away from ties.
    robot, mesh, x, q, S = _setup(seed=4, k=200)

    def true_energy(xf: np.ndarray) -> float:
        pos = xf.reshape(-1, 3)
        s = S @ xf
        return float(closest_points(q, pos, mesh.faces).sqdist.sum() + s @ s)

    x0 = x.reshape(-1)
    pr = closest_points(q, x, mesh.faces)
    g = energy(x0, B_matrix(mesh.faces, pr, robot.n_vertices), q, S).gradient
    rng = np.random.default_rng(9)
    h = 1e-6
    for _ in range(6):  # random directions: the directional derivative
        d = rng.normal(size=x0.shape)
        d /= np.linalg.norm(d)
        fd = (true_energy(x0 + h * d) - true_energy(x0 - h * d)) / (2 * h)
        assert fd == pytest.approx(g @ d, rel=1e-5, abs=1e-6 * np.linalg.norm(g))


def test_energy_parts_and_value() -> None:
    robot, mesh, x, q, S = _setup(seed=2)
    pr = closest_points(q, x, mesh.faces)
    B = B_matrix(mesh.faces, pr, robot.n_vertices)
    e = energy(x.reshape(-1), B, q, S)
    assert e.dist == pytest.approx(pr.sqdist.sum(), rel=1e-12)  # eq. 19 at the closest points
    assert e.total == pytest.approx(e.dist + e.spring)


def test_scatter_energy_equals_the_B_matrix_form() -> None:
    robot, mesh, x, q, S = _setup(seed=6, kappa=0.7)
    pr = closest_points(q, x, mesh.faces)
    B = B_matrix(mesh.faces, pr, robot.n_vertices)
    ref = energy(x.reshape(-1), B, q, S)
    got, colsum = energy_from_projection(x, q, mesh.faces, pr.face, pr.bary, pr.points, S)
    assert got.total == pytest.approx(ref.total, rel=1e-13)
    assert np.allclose(got.gradient, ref.gradient, rtol=1e-12, atol=1e-12 * np.abs(ref.gradient).max())
    Bv = barycentric_matrix(mesh.faces, pr, robot.n_vertices)
    assert np.allclose(colsum, np.asarray(Bv.sum(axis=0)).ravel())


def test_gershgorin_bound_and_the_step_decreases_energy() -> None:
    for seed in range(3):
        robot, mesh, x, q, S = _setup(seed=seed, kappa=0.5 * seed)
        pr = closest_points(q, x, mesh.faces)
        B = B_matrix(mesh.faces, pr, robot.n_vertices)
        Bv = barycentric_matrix(mesh.faces, pr, robot.n_vertices)
        L = gershgorin_bound(Bv, robot.edges, robot.n_vertices, 0.5 * seed)
        Hess = 2.0 * (B.T @ B + S.T @ S).toarray()
        assert np.linalg.eigvalsh(Hess).max() <= L * (1 + 1e-12)
        x0 = x.reshape(-1)
        e0 = energy(x0, B, q, S)
        dt = 0.1
        for gain in (0.5, 1.0, 1.9):
            v = descent_direction(e0.gradient, L, dt, gain=gain)
            assert energy(x0 + dt * v, B, q, S).total < e0.total
        # per-vertex rows: D dominates the Hessian, the scaled step also decreases E
        colsum = np.asarray(Bv.sum(axis=0)).ravel()
        rows = gershgorin_rows(colsum, robot.edges, 0.5 * seed)
        Dm12 = np.repeat(1.0 / np.sqrt(np.maximum(rows, 1e-300)), 3)
        live = np.repeat(rows > 0, 3)
        M = (Dm12[:, None] * Hess * Dm12[None, :])[np.ix_(live, live)]
        assert np.linalg.eigvalsh(M).max() <= 1 + 1e-12
        for gain in (0.5, 1.0, 1.9):
            v = descent_direction(e0.gradient, rows, dt, gain=gain)
            assert np.all(np.isfinite(v))
            assert energy(x0 + dt * v, B, q, S).total < e0.total
        v = descent_direction(e0.gradient, L, dt, gain=1.0, max_move=0.01)
        assert np.sqrt(np.sum((dt * v).reshape(-1, 3) ** 2, axis=1)).max() == pytest.approx(0.01)


# --- metrics -----------------------------------------------------------------------------


def test_metrics_match_brute_force() -> None:
    robot = get_robot("pyramid34")
    mesh = outer_mesh(robot.positions)
    q = np.random.default_rng(0).normal(size=(300, 3)) + robot.positions.mean(axis=0)
    d = shape_distances(q, robot.positions, mesh.faces, n_samples=500)
    # target -> robot: every point against every face by the plain loop of test_projection
    from test_projection import loop_reference

    d_tr = np.sqrt(loop_reference(q, robot.positions, np.asarray(mesh.faces)))
    samples = surface_samples(robot.positions, mesh.faces, 500)
    d_rt = cdist(samples, q).min(axis=1)  # robot -> target: all pairs
    assert d.target_to_robot_mean == pytest.approx(d_tr.mean(), rel=1e-10)
    assert d.target_to_robot_max == pytest.approx(d_tr.max(), rel=1e-10)
    assert d.robot_to_target_mean == pytest.approx(d_rt.mean(), rel=1e-12)
    assert d.chamfer == pytest.approx(0.5 * (d_tr.mean() + d_rt.mean()), rel=1e-10)
    assert d.hausdorff == pytest.approx(max(d_tr.max(), d_rt.max()), rel=1e-10)


def test_metrics_of_the_robot_own_surface_are_small() -> None:
    robot = get_robot("pyramid34")
    mesh = outer_mesh(robot.positions)
    q = surface_samples(robot.positions, mesh.faces, 4000)
    d = shape_distances(q, robot.positions, mesh.faces)
    assert d.target_to_robot_max < 1e-12
    assert d.chamfer < 0.05  # robot -> target: about the sample spacing
