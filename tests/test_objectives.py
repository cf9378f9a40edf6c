"""larkit.objectives: QP data against the paper's formulas and independent solves."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
import scipy.sparse as sp

from larkit.errors import InputError
from larkit.kinematics import rigidity_matrix
from larkit.objectives import DEFAULT_EPS, Formation, MinRate, Objective, SparseRate, Tracking, formation_velocity
from larkit.qp import QPProblem, solve_qp
from larkit.robots import get_robot


@pytest.fixture(scope="module")
def pyramid():
    robot = get_robot("pyramid34")
    rng = np.random.default_rng(0)
    pos = robot.positions + 0.05 * rng.normal(size=robot.positions.shape)
    return robot, pos, rigidity_matrix(pos, robot.edges)


def test_formation_velocity_matches_eq15_loop(pyramid) -> None:
    robot, pos, _ = pyramid
    ln = 1.1
    v = np.zeros_like(pos)
    for i, j in robot.edges:  # eq. 15, neighbour by neighbour
        for a, b in ((i, j), (j, i)):
            d = pos[b] - pos[a]
            v[a] += (np.linalg.norm(d) - ln) * d / np.linalg.norm(d)
    assert np.allclose(formation_velocity(pos, robot.edges, ln), v.reshape(-1), atol=1e-12)


def test_formation_is_laplacian_form_eq16_17(pyramid) -> None:
    """u = -(L (x) I3) x - d with eq. 16's d (the paper's sign of d is a slip)."""
    robot, pos, _ = pyramid
    n = robot.n_vertices
    i, j = robot.edges.T
    lap = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    lap = lap + lap.T
    lap = sp.diags(np.asarray(lap.sum(axis=1)).ravel()) - lap
    d = np.zeros_like(pos)
    for a, b in robot.edges:
        for p, q in ((a, b), (b, a)):
            d[p] += 0.8 * (pos[q] - pos[p]) / np.linalg.norm(pos[q] - pos[p])
    u = -(sp.kron(lap, sp.identity(3)) @ pos.reshape(-1)) - d.reshape(-1)
    assert np.allclose(formation_velocity(pos, robot.edges, 0.8), u, atol=1e-12)


def test_formation_shortens_long_actuators() -> None:
    robot = get_robot("tetrahedron")
    pos = robot.positions * 2.0  # every actuator longer than nominal
    u = formation_velocity(pos, robot.edges, 0.5).reshape(-1, 3)
    R = rigidity_matrix(pos, robot.edges)
    assert np.all(R @ u.reshape(-1) < 0)


def test_minrate_quadratic_form(pyramid) -> None:
    robot, pos, R = pyramid
    data = MinRate().qp_data(robot, pos, R)
    v = np.random.default_rng(1).normal(size=R.shape[1])
    assert np.isclose(v @ (data.P @ v), np.sum((R @ v) ** 2) + DEFAULT_EPS * v @ v)
    assert data.simple and np.all(data.q == 0)


def test_minrate_gram_assembly_matches_product(pyramid) -> None:
    robot, pos, R = pyramid
    P = MinRate(eps=1e-3).qp_data(robot, pos, R).P
    ref = (R.T @ R + 1e-3 * sp.identity(R.shape[1])).toarray()
    assert np.allclose(P.toarray(), ref, atol=1e-14)


def test_sparse_rate_matches_cvxpy_l1(pyramid) -> None:
    """The slack form gives the L1 minimiser of ||R x_dot||_1 under task equalities."""
    robot, pos, R = pyramid
    rng = np.random.default_rng(2)
    N = R.shape[1]
    A = sp.csr_matrix(rng.normal(size=(6, N)))
    b = rng.normal(size=6)
    data = SparseRate().qp_data(robot, pos, R)
    A_full = sp.hstack([A, sp.csr_matrix((6, data.n_extra))])
    res = solve_qp(QPProblem(data.P, data.q, A_full, b, data.G_extra, data.h_extra), "clarabel", tol=1e-10)
    x = cp.Variable(N)
    ref = cp.Problem(cp.Minimize(cp.norm1(R @ x)), [A @ x == b])
    ref.solve(solver=cp.CLARABEL)
    got = np.abs(R @ res.x[:N]).sum()
    assert got <= ref.value * (1 + 1e-4) + 1e-8
    # sparse: few actuators move
    assert np.count_nonzero(np.abs(R @ res.x[:N]) > 1e-6) < robot.n_edges


def test_tracking_minimiser_is_target(pyramid) -> None:
    robot, pos, R = pyramid
    target = np.random.default_rng(3).normal(size=R.shape[1])
    data = Tracking(target.reshape(-1, 3)).qp_data(robot, pos, R)
    res = solve_qp(QPProblem(data.P, data.q), "daqp")
    assert np.allclose(res.x, target, atol=1e-12)


def test_protocol() -> None:
    for obj in (MinRate(), SparseRate(), Formation(1.0), Tracking(np.zeros(3))):
        assert isinstance(obj, Objective)


def test_bad_input(pyramid) -> None:
    robot, pos, R = pyramid
    with pytest.raises(InputError, match="nominal_length"):
        Formation(-1.0)
    with pytest.raises(InputError, match="eps"):
        MinRate(eps=0.0)
    with pytest.raises(InputError, match=r"x_dot_star\[1\]"):
        Tracking(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(InputError, match="expected 102"):
        Tracking(np.zeros(6)).qp_data(robot, pos, R)
    with pytest.raises(InputError, match="shape"):
        Formation(np.ones(3)).qp_data(robot, pos, R)


@pytest.mark.parametrize("name", ["pyramid34", "octet-2x2x2"])
def test_minrate_cached_gram_pattern_matches_coo_build(name) -> None:
    """P from the per-graph cached pattern (step.structure) equals the COO build it replaces
    on seeded random configurations: same pattern, entries to round-off."""
    from larkit.objectives import _gram_plus_eps
    from larkit.step.structure import static_for

    robot = get_robot(name)
    st = static_for(robot.edges, robot.n_vertices)
    for seed in range(5):
        pos = robot.positions + 0.05 * np.random.default_rng(seed).normal(size=robot.positions.shape)
        for R in (st.rigidity(pos), rigidity_matrix(pos, robot.edges)):
            assert st.matches(R)
            eps = 10.0 ** -np.random.default_rng(seed).integers(2, 9)
            P = MinRate(eps=eps).qp_data(robot, pos, R).P
            ref = _gram_plus_eps(R, eps)
            assert np.array_equal(P.indptr, ref.indptr) and np.array_equal(P.indices, ref.indices)
            assert np.max(np.abs(P.data - ref.data)) <= 1e-15 * max(1.0, np.max(np.abs(ref.data)))
            assert P.has_canonical_format


def test_minrate_other_pattern_falls_back(pyramid) -> None:
    """An R that is not the graph's rigidity pattern takes the general assembly."""
    robot, pos, R = pyramid
    R2 = sp.csr_matrix(R.toarray()[::-1])  # rows permuted: another pattern, same R^T R
    from larkit.step.structure import static_for

    assert not static_for(robot.edges, robot.n_vertices).matches(R2)
    P = MinRate().qp_data(robot, pos, R2).P
    ref = (R.T @ R + DEFAULT_EPS * sp.identity(R.shape[1])).toarray()
    assert np.allclose(P.toarray(), ref, atol=1e-14)
