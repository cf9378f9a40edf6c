"""The step's cached sparsity patterns give exactly the matrices of the reference constructions."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from larkit.errors import InputError
from larkit.kinematics import rigidity_matrix
from larkit.robots import get_robot
from larkit.step.structure import static_for


def _random_graph(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = 8 + 3 * seed
    pairs = np.array([(i, j) for i in range(n) for j in range(n) if i != j])  # both orientations
    edges = pairs[rng.choice(len(pairs), 3 * n, replace=False)]
    keep = np.unique(np.sort(edges, axis=1), axis=0, return_index=True)[1]
    return rng.normal(size=(n, 3)), edges[np.sort(keep)]


def _same(a: sp.csr_matrix, b: sp.csr_matrix) -> None:
    assert a.shape == b.shape
    np.testing.assert_array_equal(a.indptr, b.indptr)
    np.testing.assert_array_equal(a.indices, b.indices)
    np.testing.assert_array_equal(a.data, b.data)


@pytest.mark.parametrize("seed", range(6))
def test_rigidity_and_rate_rows_equal_reference(seed: int) -> None:
    pos, edges = _random_graph(seed)
    st = static_for(edges, len(pos))
    for k in range(3):  # the cached record is reused across configurations
        p = pos + 0.1 * k * np.random.default_rng(k).normal(size=pos.shape)
        R = st.rigidity(p)
        ref = rigidity_matrix(p, edges)
        _same(R, ref)
        for ne in (0, 4):
            G = st.rate_rows(R, ne)
            Rp = sp.hstack([ref, sp.csr_matrix((ref.shape[0], ne))], format="csr")
            _same(G, sp.vstack([Rp, -Rp], format="csr"))
    assert static_for(edges, len(pos)) is st


def test_lattice_and_zero_length_actuator() -> None:
    robot = get_robot("pyramid34")
    _same(
        static_for(robot.edges, robot.n_vertices).rigidity(robot.positions),
        rigidity_matrix(robot.positions, robot.edges),
    )
    pos = robot.positions.copy()
    i, j = robot.edges[3]
    pos[j] = pos[i]
    with pytest.raises(InputError, match="zero length"):
        static_for(robot.edges, robot.n_vertices).rigidity(pos)


@pytest.mark.parametrize("seed", range(5))
def test_take_rows_equals_fancy_indexing(seed: int) -> None:
    from larkit.step.cuts import take_rows

    rng = np.random.default_rng(seed)
    J = sp.random(40, 30, density=0.2, format="csr", random_state=seed)
    for idx in (rng.integers(0, 40, 15), np.arange(0), np.array([3, 3, 0]), np.arange(40)[::-1]):
        _same(take_rows(J, idx), J[idx])
