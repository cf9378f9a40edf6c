"""The constraint layer: values by hand, gradients against finite differences, options."""

from __future__ import annotations

import numpy as np
import pytest

from larkit.constraints import ConstraintKind, ConstraintOptions, evaluate_constraints
from larkit.constraints.angles import incident_pairs, joint_angles
from larkit.errors import InputError
from larkit.model import ActuatorLimits, Robot
from larkit.terrain import Slope, Step

TET_POS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
TET_EDGES = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])


def tetrahedron(**limits: float) -> Robot:
    lim = {"min_length": 0.5, "max_length": 2.0, "diameter": 0.05, **limits}
    return Robot("tet", TET_POS, TET_EDGES, ActuatorLimits(**lim))  # type: ignore[arg-type]


def random_robot(seed: int, n: int = 12, m: int = 30, min_angle: float = 0.1) -> Robot:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 2, size=(n, 3))
    pairs = np.array([(i, j) for i in range(n) for j in range(i + 1, n)])
    ring = np.array([(i, (i + 1) % n) for i in range(n)])  # every vertex used
    extra = pairs[rng.choice(len(pairs), m, replace=False)]
    edges = np.unique(np.sort(np.concatenate([ring, extra]), axis=1), axis=0)
    return Robot(f"random{seed}", pos, edges, ActuatorLimits(0.3, 2.5, 0.05, min_angle=min_angle))


def finite_difference_jacobian(robot: Robot, x: np.ndarray, options: ConstraintOptions, h: float = 1e-6):
    cs0 = evaluate_constraints(robot, x.reshape(-1, 3), options)
    J = np.zeros((len(cs0), x.size))
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h
        plus = evaluate_constraints(robot, (x + e).reshape(-1, 3), options)
        minus = evaluate_constraints(robot, (x - e).reshape(-1, 3), options)
        assert np.array_equal(plus.members, cs0.members)  # same rows, so differences make sense
        J[:, k] = (plus.values - minus.values) / (2 * h)
    return cs0, J


def test_tetrahedron_values_by_hand() -> None:
    cs = evaluate_constraints(tetrahedron(min_angle=0.2), TET_POS)
    by = {k: cs.values[cs.of_kind(k)] for k in ConstraintKind}
    s2 = np.sqrt(2)
    np.testing.assert_allclose(by[ConstraintKind.MIN_LENGTH], [0.5, 0.5, 0.5, s2 - 0.5, s2 - 0.5, s2 - 0.5])
    np.testing.assert_allclose(by[ConstraintKind.MAX_LENGTH], [1, 1, 1, 2 - s2, 2 - s2, 2 - s2])
    # opposite edges of this tetrahedron are sqrt(1/2) apart; only the 3 opposite pairs share no joint
    np.testing.assert_allclose(by[ConstraintKind.CLEARANCE], np.full(3, np.sqrt(0.5) - 0.05))
    assert {tuple(r) for r in cs.members[cs.of_kind(ConstraintKind.CLEARANCE), :2]} == {(0, 5), (1, 4), (2, 3)}
    np.testing.assert_allclose(by[ConstraintKind.GROUND], [0, 0, 0, 1])
    assert np.sort(by[ConstraintKind.ANGLE] + 0.2) == pytest.approx(
        np.sort([np.pi / 2] * 3 + [np.pi / 4] * 6 + [np.pi / 3] * 3)
    )
    assert cs.describe(12) == "clearance actuators 0 (0-1) and 5 (2-3)"
    assert cs.jacobian.shape == (len(cs), 12)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("terrain", [None, Slope((0.1, -0.2), -0.5), Step(0.3, 1.0, (0.6, 0.8), ramp=0.5)])
def test_jacobian_matches_finite_differences(seed: int, terrain) -> None:
    robot = random_robot(seed)
    x = robot.positions.reshape(-1).copy()
    cs, J = finite_difference_jacobian(robot, x, ConstraintOptions(terrain=terrain))
    # FORCE rows are off by default; their gradients are checked in test_force_constraints.py
    assert set(np.unique(cs.kind)) == {int(k) for k in ConstraintKind if k is not ConstraintKind.FORCE}
    np.testing.assert_allclose(cs.jacobian.toarray(), J, atol=2e-6)


def test_within_keeps_only_near_constraints() -> None:
    robot = random_robot(7, n=20, m=60)
    full = evaluate_constraints(robot, robot.positions)
    for within in (0.0, 0.1, 0.4, 1.0):
        near = evaluate_constraints(robot, robot.positions, within=within)
        want = full.values < within
        np.testing.assert_array_equal(near.values, full.values[want])
        np.testing.assert_array_equal(near.members, full.members[want])
        np.testing.assert_allclose(near.jacobian.toarray(), full.jacobian.toarray()[want])


def test_options_switch_constraints_off() -> None:
    robot = random_robot(1)
    cs = evaluate_constraints(robot, robot.positions, ConstraintOptions(ground=False, clearance=False, min_angle=0.0))
    assert set(np.unique(cs.kind)) == {ConstraintKind.MIN_LENGTH, ConstraintKind.MAX_LENGTH}
    cs = evaluate_constraints(robot.with_limits(min_angle=0.0), robot.positions)
    assert ConstraintKind.ANGLE not in set(np.unique(cs.kind))
    cs = evaluate_constraints(robot.with_limits(min_angle=0.0), robot.positions, ConstraintOptions(min_angle=0.3))
    np.testing.assert_allclose(
        cs.values[cs.of_kind(ConstraintKind.ANGLE)],
        joint_angles(robot.positions, robot.edges, incident_pairs(robot.edges)) - 0.3,
    )


def test_incident_pairs_counts() -> None:
    robot = random_robot(3, n=15, m=50)
    triples = incident_pairs(robot.edges)
    deg = np.bincount(robot.edges.ravel(), minlength=robot.n_vertices)
    assert len(triples) == int(np.sum(deg * (deg - 1) // 2))
    for v, a, b in triples:
        assert a < b and v in robot.edges[a] and v in robot.edges[b]
    assert len({tuple(t) for t in triples}) == len(triples)


def test_folded_joint_has_opening_gradient() -> None:
    # two actuators from vertex 0 along the same ray: angle 0, gradient must open it
    pos = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0], [0, 1, 0]])
    robot = Robot("fold", pos, np.array([[0, 1], [0, 2], [0, 3]]), ActuatorLimits(0.1, 3, 0.01, min_angle=0.1))
    cs = evaluate_constraints(robot, pos, ConstraintOptions(ground=False, clearance=False))
    i = int(np.flatnonzero((cs.kind == ConstraintKind.ANGLE) & (cs.members[:, 1] == 0) & (cs.members[:, 2] == 1))[0])
    assert cs.values[i] == pytest.approx(-0.1)
    g = cs.jacobian[i].toarray().ravel()
    assert np.all(np.isfinite(g)) and np.linalg.norm(g) > 0
    step = 1e-4 * g / np.linalg.norm(g)
    after = evaluate_constraints(robot, pos + step.reshape(-1, 3), ConstraintOptions(ground=False, clearance=False))
    assert after.values[i] > cs.values[i]


def test_bad_positions() -> None:
    robot = tetrahedron()
    with pytest.raises(InputError, match="expected 4 vertices"):
        evaluate_constraints(robot, np.zeros((3, 3)))
    with pytest.raises(InputError, match="not finite"):
        evaluate_constraints(robot, np.full((4, 3), np.nan))
    with pytest.raises(InputError, match="within"):
        evaluate_constraints(robot, TET_POS, within=float("nan"))
    with pytest.raises(InputError, match=r"options\.terrain"):
        evaluate_constraints(robot, TET_POS, ConstraintOptions(terrain="flat"))  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", range(4))
def test_jacobian_assembly_equals_coo_reference(seed: int) -> None:
    """The direct CSR assembly gives exactly the matrix of the COO construction (reference)."""
    import scipy.sparse as sp

    from larkit.constraints._core import _assemble
    from larkit.constraints.angles import angle_block
    from larkit.constraints.clearance import clearance_block
    from larkit.constraints.lengths import length_blocks

    robot = random_robot(seed)
    pos = robot.positions
    lo, hi = length_blocks(pos, robot.edges, 0.3, 2.5)
    blocks = [
        (ConstraintKind.MIN_LENGTH, lo),
        (ConstraintKind.MAX_LENGTH, hi),
        (ConstraintKind.CLEARANCE, clearance_block(pos, robot.edges, 0.05)),
        (ConstraintKind.ANGLE, angle_block(pos, robot.edges, 0.1, np.inf)),
    ]
    J = _assemble(blocks, pos.size, robot.edges).jacobian
    rows = np.concatenate([np.repeat(np.arange(b.cols.shape[0]), b.cols.shape[1]) for _, b in blocks])
    offs = np.cumsum([0] + [b.cols.shape[0] for _, b in blocks])[:-1]
    rows = rows + np.concatenate([np.full(b.cols.size, o) for o, (_, b) in zip(offs, blocks, strict=True)])
    ref = sp.csr_matrix(
        (
            np.concatenate([b.vals.ravel() for _, b in blocks]),
            (rows, np.concatenate([b.cols.ravel() for _, b in blocks])),
        ),
        shape=J.shape,
    )
    ref.sum_duplicates()
    assert J.has_canonical_format
    np.testing.assert_array_equal(J.indptr, ref.indptr)
    np.testing.assert_array_equal(J.indices, ref.indices)
    np.testing.assert_array_equal(J.data, ref.data)


def test_fast_csr_equals_scipy_constructor() -> None:
    """fast_csr builds the matrix scipy's constructor builds (random patterns, empty rows,
    repeated and unsorted columns, int64 input), and sum_duplicates works on it."""
    import scipy.sparse as sp

    from larkit.constraints._block import fast_csr

    rng = np.random.default_rng(7)
    for rows, cols in ((5, 7), (1, 1), (0, 4), (30, 90)):
        counts = rng.integers(0, 6, size=rows)
        indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        indices = rng.integers(0, cols, size=int(indptr[-1])).astype(np.int64)
        data = rng.normal(size=indices.size)
        J = fast_csr(data, indices, indptr, (rows, cols))
        ref = sp.csr_matrix((data, indices, indptr), shape=(rows, cols))
        assert isinstance(J, sp.csr_matrix) and J.shape == ref.shape
        assert J.indices.dtype == ref.indices.dtype and J.indptr.dtype == ref.indptr.dtype
        assert np.array_equal(J.toarray(), ref.toarray())
        J.sum_duplicates()
        ref.sum_duplicates()
        assert np.array_equal(J.indices, ref.indices) and np.array_equal(J.data, ref.data)
        v = rng.normal(size=cols)
        assert np.array_equal(J @ v, ref @ v)


def test_fast_csr_falls_back_to_the_checked_constructor(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where scipy's private layout changed (self-test failed), the checked path is taken."""
    import larkit.constraints._block as block

    monkeypatch.setattr(block, "_FAST_OK", False)
    indptr, indices, data = np.array([0, 1, 3]), np.array([2, 0, 1]), np.array([1.0, 2.0, 3.0])
    m = block.fast_csr(data, indices, indptr, (2, 3))
    np.testing.assert_array_equal(m.toarray(), [[0, 0, 1], [2, 3, 0]])
