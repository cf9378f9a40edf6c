"""Actuator clearance rows against a brute-force loop over every pair of disjoint actuators.

For seeded random robots, ``clearance_block`` (with and without the broad phase, at
several ``within``, numpy and compiled kernels) and ``pair_block`` must give one row per
pair of actuators sharing no joint with ``d - diameter < within``, whose value, members,
columns and Jacobian entries are those of that pair's segment distance computed here pair
by pair; ``min_clearance`` is the smallest such distance.
"""

from __future__ import annotations

import numpy as np
import pytest

from larkit import kernels
from larkit.constraints.clearance import clearance_block, min_clearance, pair_block
from larkit.constraints.segments import segment_distance

JIT = [False, True] if kernels.available() else [False]


def _robot(seed: int, n: int = 11, m: int = 22) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 2.0, size=(n, 3))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    edges = np.array([pairs[k] for k in rng.choice(len(pairs), m, replace=False)])
    return x, edges


def _brute(x: np.ndarray, edges: np.ndarray, diameter: float) -> dict[tuple[int, int], tuple[float, np.ndarray]]:
    """(a, b) with a < b sharing no joint -> (d - diameter, gradient (12,)), pair by pair."""
    out = {}
    for a in range(len(edges)):
        for b in range(a + 1, len(edges)):
            if set(edges[a].tolist()) & set(edges[b].tolist()):
                continue
            sd = segment_distance(*(x[v][None] for v in (*edges[a], *edges[b])))
            out[(a, b)] = (float(sd.distance[0]) - diameter, sd.gradient()[0])
    return out


def _check(block, x: np.ndarray, edges: np.ndarray, want: dict) -> None:
    got = [tuple(m[:2]) for m in block.members.tolist()]
    assert sorted(got) == sorted(want) and len(got) == len(set(got))
    assert block.members.dtype == np.int64 and np.all(block.members[:, 2] == -1)
    for row, key in enumerate(got):
        value, grad = want[key]
        assert block.values[row] == pytest.approx(value, abs=1e-12)
        np.testing.assert_allclose(block.vals[row], grad, rtol=0, atol=1e-12)
        verts = [*edges[key[0]], *edges[key[1]]]
        np.testing.assert_array_equal(block.cols[row], [3 * v + k for v in verts for k in range(3)])


@pytest.mark.parametrize("jit", JIT)
@pytest.mark.parametrize("seed", range(3))
def test_clearance_rows_equal_the_brute_force_pairs(seed: int, jit: bool) -> None:
    x, edges = _robot(seed)
    diameter = 0.05 * (seed + 1)
    with kernels.use_jit(jit):  # the pair-by-pair reference in the same implementation
        every = _brute(x, edges, diameter)
        for within in (np.inf, 0.1, 0.5, 1.3):
            want = {k: v for k, v in every.items() if v[0] < within}
            near, every_pair = (clearance_block(x, edges, diameter, within, broadphase=b) for b in (True, False))
            _check(near, x, edges, want)
            _check(every_pair, x, edges, want)
            np.testing.assert_array_equal(near.members, every_pair.members)  # the same rows in the same order
        pairs = np.array(sorted(every))[::2]
        for within in (np.inf, 0.4):
            want = {tuple(p): every[tuple(p)] for p in pairs.tolist() if every[tuple(p)][0] < within}
            _check(pair_block(x, edges, pairs, diameter, within), x, edges, want)
        assert min_clearance(x, edges, diameter) == pytest.approx(min(v[0] for v in every.values()) + diameter)


@pytest.mark.parametrize("jit", JIT)
def test_no_disjoint_pairs_give_empty_rows_of_the_right_shapes(jit: bool) -> None:
    x = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    with kernels.use_jit(jit):
        for edges in (np.array([[0, 1], [1, 2], [0, 2]]), np.zeros((0, 2), np.int64), np.array([[0, 1]])):
            for within in (np.inf, 0.5):
                for broadphase in (True, False):
                    blk = clearance_block(x, edges, 0.05, within, broadphase=broadphase)
                    assert blk.values.shape == (0,) and blk.members.shape == (0, 3)
                    assert blk.cols.shape == (0, 12) and blk.vals.shape == (0, 12)
                    assert blk.members.dtype == np.int64 and blk.cols.dtype == np.int64
                    assert blk.values.dtype == np.float64 and blk.vals.dtype == np.float64
            assert min_clearance(x, edges, 0.05) == np.inf


def test_min_clearance_with_the_nearest_pair_just_under_and_over_one_metre() -> None:
    """Two parallel actuators 0.999 or 1.001 m apart plus a far one: the broad phase's first
    pass at 1 m finds the pair or not; the minimum is theirs either way."""
    for gap in (0.999, 1.001, 3.0):
        x = np.array([[0.0, 0, 0], [0, 0, 1], [gap, 0, 0], [gap, 0, 1], [10.0, 0, 0], [10.0, 0, 1]])
        edges = np.array([[0, 1], [2, 3], [4, 5]])
        assert min_clearance(x, edges, 0.05) == pytest.approx(gap, abs=1e-12)


def test_rows_are_kept_strictly_below_within() -> None:
    """Two parallel actuators exactly 1 m apart (dyadic coordinates, so d = 1 exactly) and
    diameter 0.25: the value 0.75 is kept for within above it, not at it ("< within")."""
    x = np.array([[0.0, 0, 0], [0, 0, 1], [1.0, 0, 0], [1.0, 0, 1]])
    edges = np.array([[0, 1], [2, 3]])
    pairs = np.array([[0, 1]])
    for within, rows in ((0.75, 0), (0.75 + 1e-12, 1)):
        for blk in (pair_block(x, edges, pairs, 0.25, within), clearance_block(x, edges, 0.25, within)):
            assert blk.values.shape == (rows,)
            if rows:
                assert blk.values[0] == 0.75
