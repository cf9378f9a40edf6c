"""Broad phase: never drops a pair closer than the threshold (checked against all pairs)."""

from __future__ import annotations

import numpy as np
import pytest

from larkit.constraints import ConstraintKind, evaluate_constraints
from larkit.constraints.broadphase import all_pairs, candidate_pairs, disjoint_mask, iter_all_pairs
from larkit.constraints.clearance import clearance_block, pair_block
from larkit.model import ActuatorLimits, Robot
from larkit.robots import get_robot


def random_robot(seed: int, n: int, m: int, spread: float) -> Robot:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, spread, size=(n, 3))
    ring = np.stack([np.arange(n), (np.arange(n) + 1) % n], axis=1)
    other = rng.integers(0, n, size=(3 * m, 2))
    other = other[other[:, 0] != other[:, 1]]
    edges = np.unique(np.sort(np.concatenate([ring, other]), axis=1), axis=0)[: max(m, n)]
    used = np.unique(edges)
    if len(used) < n:  # keep every vertex
        edges = np.concatenate([edges, ring[~np.isin(ring[:, 0], used) | ~np.isin(ring[:, 1], used)]])
        edges = np.unique(np.sort(edges, axis=1), axis=0)
    return Robot("rand", pos, edges, ActuatorLimits(0.01, 100, 0.05))


def near_pairs_all(robot: Robot, positions: np.ndarray, threshold: float) -> set[tuple[int, int]]:
    pairs = all_pairs(robot.edges)
    d = pair_block(positions, robot.edges, pairs, 0.0).values
    return {tuple(p) for p in pairs[d < threshold].tolist()}


@pytest.mark.parametrize("method", ["tree", "all"])
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("threshold", [0.0, 0.05, 0.2, 0.7, 3.0])
def test_candidates_contain_every_near_pair(seed: int, threshold: float, method: str) -> None:
    robot = random_robot(seed, n=40, m=120, spread=[1.0, 3.0, 10.0][seed % 3])
    cand = candidate_pairs(robot.positions, robot.edges, threshold, method=method)
    cset = {tuple(p) for p in cand.tolist()}
    assert len(cset) == len(cand) and np.all(cand[:, 0] < cand[:, 1])
    assert np.all(disjoint_mask(robot.edges, cand))
    missing = near_pairs_all(robot, robot.positions, threshold) - cset
    assert not missing


@pytest.mark.parametrize("seed", range(8))
def test_all_pairs_path_equals_tree_path(seed: int) -> None:
    """The cached all-pairs path (small robots) returns exactly the tree path's pairs, in order."""
    rng = np.random.default_rng(100 + seed)
    robot = random_robot(seed, n=30 + 5 * seed, m=60 + 20 * seed, spread=[0.5, 2.0, 8.0][seed % 3])
    for threshold in (0.0, 0.01, 0.3, 1.0, 5.0):
        for _ in range(2):  # the second call hits the cache
            pos = robot.positions + 0.1 * rng.normal(size=robot.positions.shape)
            a = candidate_pairs(pos, robot.edges, threshold, method="all")
            b = candidate_pairs(pos, robot.edges, threshold, method="tree")
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("seed", range(6))
def test_verlet_path_equals_tree_path(seed: int) -> None:
    """The cached neighbour list returns exactly the tree path's pairs, through small motions
    (list reused) and large ones (list rebuilt), on random robots and a lattice."""
    from larkit.constraints import broadphase

    rng = np.random.default_rng(200 + seed)
    spread = [1.0, 3.0, 10.0][seed % 3]
    robot = get_robot("octet-3x3x2") if seed == 0 else random_robot(seed, 40 + 10 * seed, 150, spread)
    pos = robot.positions.copy()
    key = robot.edges.astype(np.int64).tobytes()
    reused = backed_off = False
    for i in range(30):
        # small motions (list reused), medium and large ones (rebuilt, or backed off), each with
        # a common translation (which the list ignores)
        size = [0.0002, 0.0002, 0.01, 0.1][i % 4] * float(np.ptp(robot.positions))
        pos = pos + size * rng.normal(size=pos.shape) + rng.normal(size=3)
        for threshold in (0.0, 0.05, 0.5):
            a = candidate_pairs(pos, robot.edges, threshold, method="verlet")
            b = candidate_pairs(pos, robot.edges, threshold, method="tree")
            np.testing.assert_array_equal(a, b)
            st = broadphase._VERLET[key]
            reused |= st.uses > 0
            backed_off |= st.backoff > 0
    assert reused and backed_off  # both branches of the policy were exercised


@pytest.mark.parametrize("name", ["pyramid34", "octet-3x3x2"])
def test_lattices_match_all_pairs(name: str) -> None:
    robot = get_robot(name)
    rng = np.random.default_rng(0)
    pos = robot.positions + 0.05 * rng.normal(size=robot.positions.shape)
    for within in (0.0, 0.1, 0.5):
        fast = clearance_block(pos, robot.edges, robot.limits.diameter, within)
        slow = clearance_block(pos, robot.edges, robot.limits.diameter, within, broadphase=False)
        order_f = np.lexsort((fast.members[:, 1], fast.members[:, 0]))
        order_s = np.lexsort((slow.members[:, 1], slow.members[:, 0]))
        np.testing.assert_array_equal(fast.members[order_f], slow.members[order_s])
        np.testing.assert_array_equal(fast.values[order_f], slow.values[order_s])


def test_pair_exactly_at_threshold_is_kept() -> None:
    # two parallel unit actuators exactly 0.5 apart, their midpoints 0.5 apart: gap bound is tight
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 0.5, 0], [1, 0.5, 0], [5, 5, 5], [6, 5, 5]], float)
    edges = np.array([[0, 1], [2, 3], [4, 5], [1, 3], [3, 5]])
    cand = {tuple(p) for p in candidate_pairs(pos, edges, 0.5 + 1e-15).tolist()}
    assert (0, 1) in cand
    # collinear touching end to end at distance 0.3: bound |c_a - c_b| - h_a - h_b is exact
    pos2 = np.array([[0, 0, 0], [1, 0, 0], [1.3, 0, 0], [2.3, 0, 0]], float)
    cand2 = candidate_pairs(pos2, np.array([[0, 1], [2, 3], [1, 2]]), 0.3 + 1e-12)
    assert (0, 1) in {tuple(p) for p in cand2.tolist()}


def test_iter_all_pairs_chunks_cover_the_triangle() -> None:
    robot = random_robot(3, n=30, m=90, spread=2.0)
    m = robot.n_edges
    chunks = list(iter_all_pairs(robot.edges, chunk=37))
    got = np.concatenate(chunks)
    i, j = np.triu_indices(m, 1)
    want = np.stack([i, j], axis=1)
    want = want[disjoint_mask(robot.edges, want)]
    assert {tuple(p) for p in got.tolist()} == {tuple(p) for p in want.tolist()} and len(got) == len(want)


def test_evaluate_constraints_clearance_uses_the_same_threshold() -> None:
    robot = get_robot("octet-2x2x2")
    rng = np.random.default_rng(4)
    pos = robot.positions + 0.1 * rng.normal(size=robot.positions.shape)
    full = evaluate_constraints(robot, pos)
    near = evaluate_constraints(robot, pos, within=0.3)
    f = full.of_kind(ConstraintKind.CLEARANCE)
    n = near.of_kind(ConstraintKind.CLEARANCE)
    keep = f[full.values[f] < 0.3]
    assert {tuple(r) for r in full.members[keep].tolist()} == {tuple(r) for r in near.members[n].tolist()}


@pytest.mark.parametrize("seed", range(4))
def test_mixed_lengths_across_classes(seed: int) -> None:
    # long, medium, short and zero-length actuators side by side: every class pairing is used
    rng = np.random.default_rng(100 + seed)
    n = 60
    start = rng.uniform(0, 4, size=(n // 2, 3))
    scale = rng.choice([0.0, 0.05, 0.3, 1.0, 3.0], size=(n // 2, 1))
    end = start + scale * rng.normal(size=(n // 2, 3))
    pos = np.concatenate([start, end])
    edges = np.stack([np.arange(n // 2), np.arange(n // 2, n)], axis=1)
    for threshold in (0.0, 0.1, 0.5):
        cand = {tuple(p) for p in candidate_pairs(pos, edges, threshold).tolist()}
        pairs = all_pairs(edges)
        d = pair_block(pos, edges, pairs, 0.0).values
        near = {tuple(p) for p in pairs[d < threshold].tolist()}
        assert near <= cand
