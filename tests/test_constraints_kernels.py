"""The constraint layer's compiled-kernel branches against independent computations.

``if kernels.enabled():`` branches in :mod:`larkit.constraints` (lengths, joint angles,
segment distances, the clearance pairs, the broad phase's bounds) run only with the
kernels on. Here they run on seeded random robots and hand-made degenerate cases and are
compared with direct formulas (norms, ``arccos``, brute-force pair distances) and with the
numpy reference path (``kernels.use_jit(False)``).
"""

from __future__ import annotations

import numpy as np
import pytest

from larkit import kernels
from larkit.constraints import ConstraintOptions, evaluate_constraints
from larkit.constraints.angles import angle_block, incident_pairs, joint_angles
from larkit.constraints.broadphase import all_pairs, candidate_pairs
from larkit.constraints.clearance import clearance_block, pair_block
from larkit.constraints.lengths import length_blocks
from larkit.constraints.segments import segment_distance
from larkit.model import ActuatorLimits, Robot
from test_constraints_strength import random_robot

pytestmark = pytest.mark.skipif(not kernels.available(), reason="numba not installed")


def _robot(seed: int, n: int = 10, m: int = 24) -> Robot:
    return random_robot(seed, n, m, span=1.5, limits=ActuatorLimits(0.2, 2.5, 0.05, min_angle=0.2))


def _other(edges: np.ndarray, e: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.where(edges[e, 0] == v, edges[e, 1], edges[e, 0])


def _brute_segment(p, q, r, w, n: int = 401) -> np.ndarray:
    """Distance by dense sampling of both segments (an upper bound within ~|d|/n of the truth)."""
    s = np.linspace(0, 1, n)
    P = p[:, None, :] + s[None, :, None] * (q - p)[:, None, :]
    Q = r[:, None, :] + s[None, :, None] * (w - r)[:, None, :]
    return np.sqrt(((P[:, :, None, :] - Q[:, None, :, :]) ** 2).sum(-1).min(axis=(1, 2)))


@pytest.mark.parametrize("seed", range(3))
def test_kernel_lengths_equal_direct_norms(seed: int) -> None:
    robot = _robot(seed)
    x = robot.positions.copy()
    e = robot.edges
    x[e[0, 1]] = x[e[0, 0]]  # a zero-length actuator: u = 0
    diff = x[e[:, 0]] - x[e[:, 1]]
    L = np.array([np.sqrt(d @ d) for d in diff])
    u = np.array([d / ell if ell > 0 else np.zeros(3) for d, ell in zip(diff, L, strict=True)])
    # int32 edges and a Fortran-ordered copy of the positions: the kernel gets its own dtypes
    for xx, ee in ((x, e), (np.asfortranarray(x), e.astype(np.int32))):
        with kernels.use_jit(True):
            assert kernels.enabled()
            lo, hi = length_blocks(xx, ee, 0.2, 2.5)
        np.testing.assert_allclose(lo.values, L - 0.2, rtol=0, atol=1e-13)
        np.testing.assert_allclose(hi.values, 2.5 - L, rtol=0, atol=1e-13)
        np.testing.assert_allclose(lo.vals, np.concatenate([u, -u], axis=1), rtol=0, atol=1e-13)
        np.testing.assert_allclose(hi.vals, -np.concatenate([u, -u], axis=1), rtol=0, atol=1e-13)
        cols = np.concatenate([3 * e[:, :1] + np.arange(3), 3 * e[:, 1:] + np.arange(3)], axis=1)
        assert np.array_equal(lo.cols, cols) and np.array_equal(hi.cols, cols)
        assert np.array_equal(lo.members[:, 0], np.arange(len(e))) and np.all(lo.members[:, 1:] == -1)
        with kernels.use_jit(False):
            rlo, rhi = length_blocks(xx, ee, 0.2, 2.5)
        for a, b in ((lo, rlo), (hi, rhi)):
            np.testing.assert_allclose(a.values, b.values, rtol=0, atol=1e-13)
            np.testing.assert_allclose(a.vals, b.vals, rtol=0, atol=1e-13)


@pytest.mark.parametrize("seed", range(3))
def test_kernel_joint_angles_equal_arccos_and_the_reference(seed: int) -> None:
    robot = _robot(seed)
    x = robot.positions.copy()
    e = robot.edges
    tri = incident_pairs(e)
    # fold one joint shut (theta = 0) and stretch one open (theta = pi)
    v, a, b = tri[0]
    x[_other(e, np.array([b]), np.array([v]))[0]] = x[v] + 0.7 * (x[_other(e, np.array([a]), np.array([v]))[0]] - x[v])
    v2, a2, b2 = tri[-1]
    oa2 = _other(e, np.array([a2]), np.array([v2]))[0]
    ob2 = _other(e, np.array([b2]), np.array([v2]))[0]
    if len({v2, oa2, ob2, v, int(_other(e, np.array([a]), np.array([v]))[0])}) == 5:
        x[ob2] = x[v2] - 1.3 * (x[oa2] - x[v2])
    u = x[_other(e, tri[:, 1], tri[:, 0])] - x[tri[:, 0]]
    w = x[_other(e, tri[:, 2], tri[:, 0])] - x[tri[:, 0]]
    cos = np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
    expected = np.arccos(np.clip(cos, -1, 1))
    for xx, ee, tt in ((x, e, tri), (np.asfortranarray(x), e.astype(np.int32), tri.astype(np.int32))):
        with kernels.use_jit(True):
            got = joint_angles(xx, ee, tt)
            blk = angle_block(xx, ee, 0.2, 0.5)
        np.testing.assert_allclose(got, expected, rtol=0, atol=2e-7)  # arccos loses digits near 0 and pi
        assert got[0] == pytest.approx(0.0, abs=1e-7)
        with kernels.use_jit(False):
            ref = joint_angles(xx, ee, tt)
            rblk = angle_block(xx, ee, 0.2, 0.5)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
        assert np.array_equal(blk.members, rblk.members) and np.array_equal(blk.cols, rblk.cols)
        np.testing.assert_allclose(blk.values, rblk.values, rtol=0, atol=1e-12)
        np.testing.assert_allclose(blk.vals, rblk.vals, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_kernel_segment_distance_against_sampling_and_the_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k = 40
    p, r = rng.normal(size=(k, 3)), rng.normal(size=(k, 3))
    q, w = p + rng.normal(size=(k, 3)), r + rng.normal(size=(k, 3))
    w[::5] = r[::5] + 0.6 * (q[::5] - p[::5])  # parallel
    q[1::5] = p[1::5]  # a point
    mid = 0.5 * (p[2::5] + q[2::5])  # crossing at an interior point
    r[2::5], w[2::5] = mid - 0.3 * rng.normal(size=mid.shape), mid
    w[2::5] = 2 * mid - r[2::5]
    with kernels.use_jit(True):
        sd = segment_distance(p, q, r, w)
        listed = segment_distance(p.tolist(), q.tolist(), r.tolist(), w.tolist())  # lists, not arrays
    brute = _brute_segment(p, q, r, w, n=201)
    assert np.all(sd.distance <= brute + 1e-12)
    assert np.all(sd.distance >= brute - 0.02 * (1 + brute))
    # the closest points are where they are said to be, and the normal joins them
    P = p + sd.s[:, None] * (q - p)
    Q = r + sd.t[:, None] * (w - r)
    np.testing.assert_allclose(np.linalg.norm(P - Q, axis=1), sd.distance, rtol=0, atol=1e-12)
    pos = sd.distance > 1e-9
    np.testing.assert_allclose(sd.normal[pos] * sd.distance[pos, None], (P - Q)[pos], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(sd.normal, axis=1), 1.0, rtol=0, atol=1e-12)
    with kernels.use_jit(False):
        ref = segment_distance(p, q, r, w)
    for field in ("distance", "s", "t", "normal"):
        got, want = getattr(sd, field), getattr(ref, field)
        if field == "normal":  # a tie-break where the segments touch (round-off decides it)
            got, want = got[pos], want[pos]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=field)
        np.testing.assert_array_equal(getattr(listed, field), getattr(sd, field), err_msg=field)


@pytest.mark.parametrize("seed", range(3))
def test_kernel_clearance_pairs_against_brute_force(seed: int) -> None:
    robot = _robot(seed)
    x, e, d = robot.positions, robot.edges, robot.limits.diameter
    pairs = all_pairs(e)
    ea, eb = e[pairs[:, 0]], e[pairs[:, 1]]
    brute = _brute_segment(x[ea[:, 0]], x[ea[:, 1]], x[eb[:, 0]], x[eb[:, 1]], n=61) - d
    slack = 0.05  # sampling at 1/60 of segments up to ~2.6 m long overestimates by < 0.05 m
    idx = {tuple(m): i for i, m in enumerate(pairs)}
    for within in (np.inf, 0.3):
        for pp, ee in ((pairs, e), (pairs.astype(np.int32), e.astype(np.int32))):
            with kernels.use_jit(True):
                blk = pair_block(x, ee, pp, d, within)
            rows = np.array([idx[tuple(m)] for m in blk.members[:, :2]], dtype=np.int64)
            assert np.all(blk.values <= brute[rows] + 1e-12) and np.all(blk.values >= brute[rows] - slack)
            assert np.all(blk.values < within) and np.all(blk.members[:, 2] == -1)
            # every pair below within is kept (those sampled below within - slack surely are)
            assert {tuple(m) for m in pairs[brute < within - slack]} <= {tuple(m) for m in blk.members[:, :2]}
            with kernels.use_jit(False):
                ref = pair_block(x, ee, pp, d, within)
            assert np.array_equal(blk.members, ref.members) and np.array_equal(blk.cols, ref.cols)
            np.testing.assert_allclose(blk.values, ref.values, rtol=0, atol=1e-12)
            np.testing.assert_allclose(blk.vals, ref.vals, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_kernel_broad_phase_keeps_every_near_pair(seed: int) -> None:
    robot = _robot(seed, n=14, m=40)
    x, e = robot.positions, robot.edges
    pairs = all_pairs(e)
    ea, eb = e[pairs[:, 0]], e[pairs[:, 1]]
    exact = segment_distance(x[ea[:, 0]], x[ea[:, 1]], x[eb[:, 0]], x[eb[:, 1]]).distance
    for thr in (0.05, 0.2, 0.5):
        near = {tuple(p) for p in pairs[exact < thr]}
        for method in ("all", "tree", "verlet"):
            with kernels.use_jit(True):
                got = candidate_pairs(x, e, thr, method=method)
            with kernels.use_jit(False):
                ref = candidate_pairs(x, e, thr, method=method)
            assert np.array_equal(got, ref), (method, thr)
            assert near <= {tuple(p) for p in got}, (method, thr)
            assert np.all(got[:, 0] < got[:, 1])


def test_kernel_evaluate_constraints_equals_the_reference() -> None:
    robot = _robot(5)
    x = robot.positions
    for within in (np.inf, 0.3):
        out = {}
        for flag in (True, False):
            with kernels.use_jit(flag):
                out[flag] = evaluate_constraints(robot, x, ConstraintOptions(), within=within)
        a, b = out[True], out[False]
        assert np.array_equal(a.kind, b.kind) and np.array_equal(a.members, b.members)
        np.testing.assert_allclose(a.values, b.values, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.jacobian.toarray(), b.jacobian.toarray(), rtol=0, atol=1e-12)
        with kernels.use_jit(True):
            blk = clearance_block(x, robot.edges, robot.limits.diameter, within, broadphase=False)
        with kernels.use_jit(False):
            rblk = clearance_block(x, robot.edges, robot.limits.diameter, within, broadphase=False)
        assert np.array_equal(blk.members, rblk.members)
        np.testing.assert_allclose(blk.values, rblk.values, rtol=0, atol=1e-12)
