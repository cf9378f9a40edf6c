"""Differential kinematics (§III) against finite differences and first principles."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import random_framework
from larkit.kinematics import (
    H_matrix,
    centre_of_mass,
    com_matrix,
    contact_matrix,
    edge_laplacian,
    forward_kinematics,
    lengths,
    master_slave_split,
    paper_order,
    rigid_motion_contacts,
    rigidity_matrix,
)
from larkit.rigidity import trivial_motions
from larkit.robots import get_robot


@pytest.mark.parametrize("seed", range(5))
def test_rigidity_matrix_matches_finite_differences_of_lengths(seed: int) -> None:
    rng = np.random.default_rng(seed)
    robot = random_framework(rng, 7)
    x = robot.positions.reshape(-1)
    R = rigidity_matrix(robot.positions, robot.edges, dense=True)
    h = 1e-6
    J = np.empty_like(R)
    for c in range(x.size):
        e = np.zeros_like(x)
        e[c] = h
        J[:, c] = (lengths((x + e).reshape(-1, 3), robot.edges) - lengths((x - e).reshape(-1, 3), robot.edges)) / (
            2 * h
        )
    np.testing.assert_allclose(R, J, atol=1e-8)


def test_sparse_and_dense_rigidity_matrix_agree(catalogue_robot) -> None:
    Rs = rigidity_matrix(catalogue_robot.positions, catalogue_robot.edges)
    Rd = rigidity_matrix(catalogue_robot.positions, catalogue_robot.edges, dense=True)
    assert sp.issparse(Rs)
    np.testing.assert_array_equal(Rs.toarray(), Rd)
    # Each row holds exactly two unit vectors of opposite sign.
    assert np.all(Rs.getnnz(axis=1) <= 6)
    np.testing.assert_allclose(np.linalg.norm(Rd, axis=1), np.sqrt(2.0))


def test_rigid_motions_are_in_the_null_space(catalogue_robot) -> None:
    R = rigidity_matrix(catalogue_robot.positions, catalogue_robot.edges)
    T = trivial_motions(catalogue_robot.positions)
    assert T.shape[1] == 6
    assert np.abs(R @ T).max() < 1e-12


@pytest.mark.parametrize("seed", range(4))
def test_rigidity_matrix_invariant_under_rigid_motion_and_scale(seed: int) -> None:
    rng = np.random.default_rng(seed)
    robot = random_framework(rng, 6)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Q *= np.sign(np.linalg.det(Q))
    t = rng.normal(size=3)
    moved = robot.positions @ Q.T * 2.5 + t
    R0 = rigidity_matrix(robot.positions, robot.edges, dense=True)
    R1 = rigidity_matrix(moved, robot.edges, dense=True)
    # Rotating the frame rotates each vertex block: R1 = R0 (I (x) Q^T); scale drops out.
    np.testing.assert_allclose(R1, R0 @ np.kron(np.eye(robot.n_vertices), Q.T), atol=1e-12)
    np.testing.assert_allclose(lengths(moved, robot.edges), 2.5 * lengths(robot.positions, robot.edges))


def test_squared_length_is_the_partial_laplacian_quadratic_form() -> None:
    rng = np.random.default_rng(3)
    robot = random_framework(rng, 6)
    x = robot.positions.reshape(-1)
    L = lengths(robot.positions, robot.edges)
    for k, e in enumerate(robot.edges):
        Q = edge_laplacian(robot.n_vertices, e)
        assert x @ (Q @ x) == pytest.approx(L[k] ** 2, rel=1e-12)


def test_com_matrix_with_masses() -> None:
    rng = np.random.default_rng(1)
    pos = rng.normal(size=(5, 3))
    masses = rng.uniform(0.5, 2.0, size=5)
    M = com_matrix(masses)
    assert M.shape == (3, 15)
    np.testing.assert_allclose(M @ pos.reshape(-1), (masses[:, None] * pos).sum(0) / masses.sum())
    np.testing.assert_allclose(centre_of_mass(pos, masses), M @ pos.reshape(-1))


def test_contact_rows_pick_coordinates() -> None:
    C = contact_matrix(4, [1, 3], ["xyz", "z"])
    x_dot = np.arange(12.0)
    np.testing.assert_array_equal(C @ x_dot, [3, 4, 5, 11])


def test_contact_matrix_equals_the_coo_construction() -> None:
    import scipy.sparse as sp

    rng = np.random.default_rng(4)
    for _ in range(5):
        verts = rng.choice(30, size=7, replace=False)
        coords = ["".join(c for c in "xyz" if rng.random() < 0.6) or "z" for _ in verts]
        C = contact_matrix(30, verts, coords)
        cols = [3 * int(v) + "xyz".index(c) for v, cs in zip(verts, coords, strict=True) for c in cs]
        ref = sp.coo_matrix((np.ones(len(cols)), (np.arange(len(cols)), cols)), shape=(len(cols), 90)).tocsr()
        assert C.has_canonical_format and C.shape == ref.shape
        for a in ("indptr", "indices", "data"):
            assert np.array_equal(getattr(C, a), getattr(ref, a)), a


def test_paper_order_is_coordinate_major() -> None:
    pos = np.arange(12.0).reshape(4, 3)
    x = pos.reshape(-1)
    np.testing.assert_array_equal(x[paper_order(4)], np.concatenate([pos[:, 0], pos[:, 1], pos[:, 2]]))


def _base_contacts(robot):
    verts, coords = rigid_motion_contacts(robot.positions)
    C = contact_matrix(robot.n_vertices, verts, coords)
    assert C.shape[0] == 6
    return C


@pytest.mark.parametrize("name", ["tetrahedron", "octahedron", "braced-cube", "fig2-minimal"])
def test_forward_kinematics_round_trip_minimally_rigid(name: str) -> None:
    robot = get_robot(name)
    R = rigidity_matrix(robot.positions, robot.edges)
    C = _base_contacts(robot)
    H = H_matrix(R, C)
    assert H.shape[0] == H.shape[1]  # Prop. 1: square
    rng = np.random.default_rng(0)
    L_dot = rng.normal(size=robot.n_edges)
    F_dot = rng.normal(size=C.shape[0])
    sol = forward_kinematics(R, C, L_dot, F_dot)
    assert sol.unique and sol.realisable
    np.testing.assert_allclose(R @ sol.x_dot, L_dot, atol=1e-10)
    np.testing.assert_allclose(C @ sol.x_dot, F_dot, atol=1e-10)
    np.testing.assert_allclose(sol.x_dot, np.linalg.solve(H.toarray(), np.concatenate([L_dot, F_dot])), atol=1e-10)


def test_over_constrained_needs_coordinated_rates() -> None:
    robot = get_robot("pyramid34")
    R = rigidity_matrix(robot.positions, robot.edges)
    C = _base_contacts(robot)
    rng = np.random.default_rng(2)
    # A random command is not realisable: 12 self-stresses constrain it (eq. 10).
    bad = forward_kinematics(R, C, rng.normal(size=robot.n_edges))
    assert not bad.realisable and bad.residual > 1e-3
    # Rates produced by an actual motion are.
    x_dot = rng.normal(size=3 * robot.n_vertices)
    x_dot -= np.linalg.lstsq(C.toarray(), C @ x_dot, rcond=None)[0]  # satisfy C x_dot = 0 approx
    good_L = R @ x_dot
    good_F = C @ x_dot
    sol = forward_kinematics(R, C, good_L, good_F)
    assert sol.realisable and sol.unique
    np.testing.assert_allclose(sol.x_dot, x_dot, atol=1e-9)


def test_master_slave_split_reproduces_slaves() -> None:
    robot = get_robot("pyramid34")
    R = rigidity_matrix(robot.positions, robot.edges)
    C = _base_contacts(robot)
    H = H_matrix(R, C)
    split = master_slave_split(H)
    assert len(split.master) == 3 * robot.n_vertices
    assert len(split.slave) == 12 and split.U2.shape == (H.shape[0], 12)
    assert np.linalg.matrix_rank(H.toarray()[split.master]) == 3 * robot.n_vertices
    rng = np.random.default_rng(5)
    x_dot = rng.normal(size=3 * robot.n_vertices)
    rates = H @ x_dot
    assert split.is_realisable(rates)
    np.testing.assert_allclose(split.complete(rates[split.master]), rates, atol=1e-9)
    # Perturbing one slave breaks eq. 10.
    rates[split.slave[0]] += 0.1
    assert not split.is_realisable(rates)
    # Masters commanded freely give x_dot through H_m^{-1} (eq. 9).
    m_rates = rng.normal(size=len(split.master))
    full = split.complete(m_rates)
    sol = forward_kinematics(R, C, full[: robot.n_edges], full[robot.n_edges :])
    assert sol.realisable


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 9), density=st.floats(0.1, 1.0))
def test_properties_on_random_frameworks(seed: int, n: int, density: float) -> None:
    """Rigid motions lie in null(R); R x_dot is the first-order change of every length."""
    rng = np.random.default_rng(seed)
    robot = random_framework(rng, n, density)
    R = rigidity_matrix(robot.positions, robot.edges)
    T = trivial_motions(robot.positions)
    assert np.abs(R @ T).max() < 1e-9
    x_dot = rng.normal(size=3 * n)
    h = 1e-7
    L_plus = lengths(robot.positions + h * x_dot.reshape(-1, 3), robot.edges)
    L_minus = lengths(robot.positions - h * x_dot.reshape(-1, 3), robot.edges)
    np.testing.assert_allclose(R @ x_dot, (L_plus - L_minus) / (2 * h), atol=1e-5)
