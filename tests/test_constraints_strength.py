"""The constraint layer against independent computations (issue 22: mutants in constraints/).

Every property is checked against a second method: dense sampling for the Lipschitz
bisection, the full evaluation for the subset evaluation, central finite differences for
gradients, pairwise brute force for the combinatorics.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from larkit.constraints import ConstraintKind, ConstraintOptions, evaluate_constraints
from larkit.constraints.bisection import lipschitz_bisect
from larkit.constraints.obstacles import Box, Cylinder
from larkit.constraints.subset import evaluate_subset
from larkit.model import ActuatorLimits, Robot
from larkit.terrain import Slope, Step

DENSE = np.linspace(0.0, 1.0, 200_001)


def wave(k: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Items ``g_i(t) = c_i + b_i sin(w_i t + phi_i)`` with their exact Lipschitz constants."""
    rng = np.random.default_rng(seed)
    c = rng.uniform(-0.2, 1.0, k)
    b = rng.uniform(0.1, 1.0, k)
    w = rng.uniform(1.0, 12.0, k)
    phi = rng.uniform(0, 2 * np.pi, k)
    return c, b, w, phi


def make_g(c, b, w, phi, calls: list | None = None):
    def g(items: np.ndarray, t: np.ndarray) -> np.ndarray:
        if calls is not None:
            calls.append((items.copy(), t.copy()))
        return c[items] + b[items] * np.sin(w[items] * t + phi[items])

    return g


def dense_min(c, b, w, phi) -> tuple[np.ndarray, np.ndarray]:
    """The exact minimum over [0, 1] (a trough of the sine, else an end) and dense samples."""
    vals = c[:, None] + b[:, None] * np.sin(w[:, None] * DENSE[None] + phi[:, None])
    k = np.ceil((phi - 1.5 * np.pi) / (2 * np.pi))  # first trough at or after t = 0
    trough = (1.5 * np.pi + 2 * np.pi * k - phi) / w <= 1.0
    ends = np.minimum(c + b * np.sin(phi), c + b * np.sin(w + phi))
    exact = np.where(trough, c - b, ends)
    assert np.all(vals.min(axis=1) >= exact - 1e-12) and np.all(vals.min(axis=1) <= exact + 1e-8)
    return exact, vals


@pytest.mark.parametrize("seed", range(3))
def test_bisection_bound_is_below_and_close_to_the_true_minimum(seed: int) -> None:
    c, b, w, phi = wave(12, seed)
    g = make_g(c, b, w, phi)
    k = np.arange(12)
    true_min, _ = dense_min(c, b, w, phi)
    floor = np.full(12, -10.0)  # every item provable: only the resolution drives refinement
    r = lipschitz_bisect(g, b * w, g(k, np.zeros(12)), g(k, np.ones(12)), floor, 22, resolution=1e-5, prune=False)
    assert not r.violated.any() and not r.uncertified.any()
    assert np.all(np.isinf(r.t_bad))
    assert np.all(r.bound <= true_min + 1e-12)
    assert np.all(r.best >= true_min - 1e-12)
    np.testing.assert_allclose(g(k, r.t_min), r.best, rtol=0, atol=0)  # best is the sample at t_min
    # The global minimum item is refined to the resolution (the target is the smallest sample).
    i = int(np.argmin(true_min))
    assert r.bound[i] >= true_min[i] - 1e-5
    assert r.best[i] <= true_min[i] + 1e-5


@pytest.mark.parametrize("seed", range(3))
def test_bisection_violation_and_first_bad_t_against_sampling(seed: int) -> None:
    c, b, w, phi = wave(16, seed + 10)
    g = make_g(c, b, w, phi)
    k = np.arange(16)
    true_min, vals = dense_min(c, b, w, phi)
    floor = np.full(16, 0.05)
    g0, g1 = g(k, np.zeros(16)), g(k, np.ones(16))
    r = lipschitz_bisect(g, b * w, g0, g1, floor, 24)
    below = vals < floor[:, None]
    for i in range(16):
        if true_min[i] < floor[i] - 1e-6:  # a clear violation is found
            assert r.violated[i] and not r.uncertified[i]
            first = DENSE[np.argmax(below[i])]
            # [0, t_bad) is proven: no sample below the floor there; and t_bad is not far before it
            assert r.t_bad[i] <= first + 1e-9
            assert r.t_bad[i] >= first - 1e-3
            assert r.best[i] < floor[i]
        elif true_min[i] > floor[i] + 1e-6:
            assert not r.violated[i] and not r.uncertified[i]
            assert np.isinf(r.t_bad[i])
            assert floor[i] <= r.bound[i] <= true_min[i] + 1e-12
        assert r.bound[i] <= r.best[i]


def test_bisection_end_values_violating() -> None:
    g = make_g(np.array([0.5, 0.5]), np.array([0.0, 0.0]), np.array([1.0, 1.0]), np.array([0.0, 0.0]))
    r = lipschitz_bisect(g, np.array([1.0, 1.0]), np.array([-0.1, 0.5]), np.array([0.5, -0.1]), np.zeros(2), 8)
    assert r.violated.tolist() == [True, True]
    # a violation at t = 0 makes nothing safe; one at t = 1 leaves [0, 1 - 2^-8) proven (g = 0.5 inside)
    assert r.t_bad[0] == 0.0
    assert 1.0 - 2.0**-7 <= r.t_bad[1] <= 1.0
    assert r.t_min.tolist() == [0.0, 1.0]
    assert r.best.tolist() == [-0.1, -0.1]


def test_bisection_uncertified_at_max_depth_and_proven_deeper() -> None:
    # g = 1e-3 + 0.5 |t - 1/3| with a loose (valid) Lipschitz constant 5: depth 2 cannot prove it
    def g(items: np.ndarray, t: np.ndarray) -> np.ndarray:
        return 1e-3 + 0.5 * np.abs(t - 1.0 / 3.0)

    g0, g1 = g(np.zeros(1, int), np.zeros(1)), g(np.zeros(1, int), np.ones(1))
    shallow = lipschitz_bisect(g, np.array([5.0]), g0, g1, np.zeros(1), 2)
    assert shallow.uncertified[0] and not shallow.violated[0]
    assert shallow.bound[0] < 0  # the unproven intervals' bound counts
    assert 0.0 <= shallow.t_bad[0] <= 1.0 / 3.0
    deep = lipschitz_bisect(g, np.array([5.0]), g0, g1, np.zeros(1), 12)
    assert not deep.uncertified[0] and not deep.violated[0]
    assert 0.0 <= deep.bound[0] <= 1e-3


def test_bisection_prune_skips_intervals_after_a_violation() -> None:
    c, b, w, phi = np.array([0.2]), np.array([0.5]), np.array([9.0]), np.array([0.0])
    # g = 0.2 + 0.5 sin(9 t): first below 0 at t = (pi + asin(0.4)) / 9 ~ 0.395
    k = np.zeros(1, dtype=int)
    calls_p: list = []
    calls_n: list = []
    gp, gn = make_g(c, b, w, phi, calls_p), make_g(c, b, w, phi, calls_n)
    g0, g1 = gp(k, np.zeros(1)), gp(k, np.ones(1))
    calls_p.clear()
    rp = lipschitz_bisect(gp, b * w, g0, g1, np.zeros(1), 14, prune=True)
    rn = lipschitz_bisect(gn, b * w, g0, g1, np.zeros(1), 14, prune=False)
    assert rp.violated[0] and rn.violated[0]
    n_p, n_n = sum(len(t) for _, t in calls_p), sum(len(t) for _, t in calls_n)
    assert n_p < n_n
    first = (np.pi + np.arcsin(0.4)) / 9.0
    assert rp.t_bad[0] == pytest.approx(first, abs=1e-3) and rn.t_bad[0] == pytest.approx(first, abs=1e-3)
    # without pruning every interval stays, so the bound is below the true minimum (-0.3)
    assert rn.bound[0] <= -0.3 + 1e-12


def test_bisection_hard_cap_reports_unproven(monkeypatch: pytest.MonkeyPatch) -> None:
    import larkit.constraints.bisection as bis

    monkeypatch.setattr(bis, "HARD_MAX_INTERVALS", 3)

    def g(items: np.ndarray, t: np.ndarray) -> np.ndarray:
        return 1e-4 + 0.0 * t

    one = np.full(1, 1e-4)
    r = bis.lipschitz_bisect(g, np.array([1.0]), one, one, np.zeros(1), 30)
    assert r.uncertified[0] and not r.violated[0]
    assert r.bound[0] < 0


# ---- evaluate_subset against the full evaluation ----------------------------------------


def random_robot(
    seed: int, n: int = 10, m: int = 24, *, span: float = 2.0, limits: ActuatorLimits | None = None
) -> Robot:
    """A ring of ``n`` joints in a cube of side ``span`` plus ``m`` random chords (seeded)."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, span, size=(n, 3))
    pairs = np.array([(i, j) for i in range(n) for j in range(i + 1, n)])
    ring = np.array([(i, (i + 1) % n) for i in range(n)])
    extra = pairs[rng.choice(len(pairs), m, replace=False)]
    edges = np.unique(np.sort(np.concatenate([ring, extra]), axis=1), axis=0)
    return Robot(f"random{seed}", pos, edges, limits or ActuatorLimits(0.3, 2.5, 0.05))


OBSTACLES = (Box((1.0, 1.0, 1.0), (0.6, 0.4, 0.5), 0.3), Cylinder((0.5, 1.5), 0.3, 0.2, 1.4))


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("terrain", [None, Slope((0.1, -0.2), -0.5), Step(0.3, 1.0, (0.6, 0.8), ramp=0.5)])
def test_subset_equals_the_full_evaluation(seed: int, terrain) -> None:
    robot = random_robot(seed)
    opts = ConstraintOptions(terrain=terrain, obstacles=OBSTACLES)
    cs = evaluate_constraints(robot, robot.positions, opts)
    rng = np.random.default_rng(seed)
    rows = rng.permutation(len(cs))[: max(1, len(cs) // 2)]
    sub = type(cs)(cs.values[rows], cs.jacobian[rows], cs.kind[rows], cs.members[rows], cs.edges)
    # At another configuration: the same rows of the full evaluation there.
    p = robot.positions + rng.normal(scale=0.05, size=robot.positions.shape)
    full = evaluate_constraints(robot, p, opts)
    index = {(int(k), *map(int, m)): i for i, (k, m) in enumerate(zip(full.kind, full.members, strict=True))}
    ref = [index[(int(k), *map(int, m))] for k, m in zip(sub.kind, sub.members, strict=True)]
    values, J = evaluate_subset(robot, sub, p, terrain, OBSTACLES)
    assert set(np.unique(sub.kind)) >= {0, 1, 2, 3}
    np.testing.assert_allclose(values, full.values[ref], rtol=0, atol=1e-12)
    np.testing.assert_allclose(J.toarray(), full.jacobian[ref].toarray(), rtol=0, atol=1e-12)
    assert J.shape == (len(rows), 3 * robot.n_vertices)


def test_subset_refuses_angle_force_rows_and_obstacle_rows_without_obstacles() -> None:
    robot = random_robot(0)
    cs = evaluate_constraints(robot, robot.positions, ConstraintOptions(min_angle=0.1, obstacles=OBSTACLES))
    with pytest.raises(ValueError, match=r"^evaluate_subset: ANGLE and FORCE rows are not supported$"):
        evaluate_subset(robot, cs, robot.positions, None, OBSTACLES)
    obs = cs.of_kind(ConstraintKind.OBSTACLE)
    assert obs.size
    sub = type(cs)(cs.values[obs], cs.jacobian[obs], cs.kind[obs], cs.members[obs], cs.edges)
    with pytest.raises(ValueError, match=r"^evaluate_subset: OBSTACLE rows need the obstacles$"):
        evaluate_subset(robot, sub, robot.positions, None)
    force = type(cs)(cs.values[:1], cs.jacobian[:1], np.array([int(ConstraintKind.FORCE)], np.int8), cs.members[:1])
    with pytest.raises(ValueError, match=r"^evaluate_subset: ANGLE and FORCE rows are not supported$"):
        evaluate_subset(robot, force, robot.positions, None)


# ---- joint angles ------------------------------------------------------------------------


def test_incident_pairs_equal_brute_force_enumeration() -> None:
    from larkit.constraints.angles import incident_pairs

    robot = random_robot(4, n=9, m=20)
    e = robot.edges
    want = sorted(
        (v, a, b)
        for v in range(robot.n_vertices)
        for a in range(len(e))
        for b in range(a + 1, len(e))
        if v in e[a] and v in e[b]
    )
    got = incident_pairs(e)
    assert got.dtype == np.int64 and got.shape == (len(want), 3)
    assert [tuple(map(int, r)) for r in got] == want  # sorted by vertex, then edges
    assert incident_pairs(np.zeros((0, 2), dtype=np.int64)).shape == (0, 3)


def test_incident_pairs_cache_serves_each_graph_its_own_pairs() -> None:
    from larkit.constraints import angles

    graphs = [random_robot(s, n=6 + s % 3, m=6).edges for s in range(11)]  # more than the cache holds
    for _ in range(2):
        for e in graphs:
            hit = angles._cached_incident_pairs(e)
            np.testing.assert_array_equal(hit, angles.incident_pairs(e))
            assert not hit.flags.writeable
    assert len(angles._CACHE) <= 8
    # the same edges in another array (other dtype) are the same graph
    e = graphs[-1]
    np.testing.assert_array_equal(angles._cached_incident_pairs(e.astype(np.int32)), angles.incident_pairs(e))


def arccos_angle(u: np.ndarray, w: np.ndarray) -> float:
    c = float(u @ w) / (np.linalg.norm(u) * np.linalg.norm(w))
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def test_joint_angles_against_arccos() -> None:
    from larkit.constraints.angles import incident_pairs, joint_angles

    robot = random_robot(5)
    p, e = robot.positions, robot.edges
    tri = incident_pairs(e)
    got = joint_angles(p, e, tri)
    for (v, a, b), th in zip(tri, got, strict=True):
        oa = e[a, 1] if e[a, 0] == v else e[a, 0]
        ob = e[b, 1] if e[b, 0] == v else e[b, 0]
        assert th == pytest.approx(arccos_angle(p[oa] - p[v], p[ob] - p[v]), abs=1e-7)


def angle_fd(pos: np.ndarray, edges: np.ndarray, min_angle: float, h: float = 1e-6) -> tuple[object, np.ndarray]:
    from larkit.constraints.angles import angle_block

    blk = angle_block(pos, edges, min_angle)
    J = np.zeros((blk.values.size, pos.size))
    for k in range(pos.size):
        d = np.zeros(pos.size)
        d[k] = h
        plus = angle_block(pos + d.reshape(-1, 3), edges, min_angle).values
        minus = angle_block(pos - d.reshape(-1, 3), edges, min_angle).values
        J[:, k] = (plus - minus) / (2 * h)
    return blk, J


def dense_jac(blk, n: int) -> np.ndarray:
    J = np.zeros((blk.values.size, 3 * n))
    for i in range(blk.values.size):
        np.add.at(J[i], blk.cols[i], blk.vals[i])
    return J


@pytest.mark.parametrize("seed", range(3))
def test_angle_gradient_matches_finite_differences(seed: int) -> None:
    robot = random_robot(seed + 20)
    blk, J = angle_fd(robot.positions, robot.edges, 0.2)
    np.testing.assert_allclose(dense_jac(blk, robot.n_vertices), J, atol=1e-6)
    assert blk.members.dtype == np.int64 and blk.members.shape == (blk.values.size, 3)


def test_angle_within_keeps_near_rows_with_their_gradients() -> None:
    from larkit.constraints.angles import angle_block

    robot = random_robot(7)
    full = angle_block(robot.positions, robot.edges, 0.2)
    within = float(np.median(full.values))
    near = angle_block(robot.positions, robot.edges, 0.2, within)
    keep = np.flatnonzero(full.values < within)
    assert 0 < keep.size < full.values.size
    np.testing.assert_array_equal(near.members, full.members[keep])
    np.testing.assert_array_equal(near.cols, full.cols[keep])
    np.testing.assert_allclose(near.vals, full.vals[keep], rtol=0, atol=0)
    np.testing.assert_allclose(near.values, full.values[keep], rtol=0, atol=0)


def test_angle_degenerate_joints() -> None:
    """Closed (theta = 0): the gradient opens the angle in a direction normal to both;
    straight (theta = pi): zero gradient; a zero-length actuator: theta = 0, zero gradient."""
    from larkit.constraints.angles import angle_block

    pos = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [-1.5, 0, 0], [0, 0, 0.0], [0.3, 0.4, 0.0]])
    edges = np.array([[0, 1], [0, 2], [0, 3], [0, 4], [5, 0]])
    blk = angle_block(pos, edges, 0.1)
    J = dense_jac(blk, 6)
    rows = {tuple(map(int, m[1:])): i for i, m in enumerate(blk.members)}
    closed = rows[(0, 1)]
    assert blk.values[closed] == pytest.approx(-0.1)
    gu, gw = J[closed, 3:6], J[closed, 6:9]  # d theta / d p1, d p2
    assert np.linalg.norm(gu) == pytest.approx(1.0) and np.linalg.norm(gw) == pytest.approx(0.5)
    assert abs(gu[0]) < 1e-12 and abs(gw[0]) < 1e-12  # normal to the actuators
    assert gu @ gw < 0  # opposite sides: moving both along the gradient opens the angle
    np.testing.assert_allclose(J[closed, 0:3], -(gu + gw), atol=1e-15)
    d = 1e-4 * J[closed] / np.linalg.norm(J[closed])
    assert angle_block(pos + d.reshape(-1, 3), edges, 0.1).values[closed] > blk.values[closed] + 1e-5
    straight = rows[(0, 2)]
    assert blk.values[straight] == pytest.approx(np.pi - 0.1)
    assert np.all(J[straight] == 0)
    for other in (0, 1, 2):  # actuator 3 has zero length
        i = rows[(other, 3)]
        assert blk.values[i] == -0.1 and np.all(J[i] == 0)
    # the edge stored as (5, 0): its other end is vertex 5
    i = rows[(0, 4)]
    assert blk.values[i] + 0.1 == pytest.approx(arccos_angle(pos[1], pos[5]), abs=1e-12)
    assert set(blk.cols[i].tolist()) == set(range(0, 6)) | set(range(15, 18))


# ---- lengths, ground, members and names ----------------------------------------------------


def test_length_blocks_against_direct_norms_and_a_zero_length_actuator() -> None:
    from larkit.constraints.lengths import length_blocks

    rng = np.random.default_rng(3)
    pos = rng.uniform(-1, 1, size=(5, 3))
    pos[4] = pos[3]  # actuator (3, 4) has zero length
    edges = np.array([[0, 1], [2, 0], [1, 3], [3, 4]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the zero-length actuator divides 0 by 0 silently
        lo, hi = length_blocks(pos, edges, 0.2, 1.5)
    L = np.array([np.linalg.norm(pos[i] - pos[j]) for i, j in edges])
    np.testing.assert_allclose(lo.values, L - 0.2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(hi.values, 1.5 - L, rtol=0, atol=1e-15)
    for blk, sign in ((lo, 1.0), (hi, -1.0)):
        assert blk.members.tolist() == [[k, -1, -1] for k in range(4)]
        assert blk.cols.tolist() == [[3 * i, 3 * i + 1, 3 * i + 2, 3 * j, 3 * j + 1, 3 * j + 2] for i, j in edges]
        for k, (i, j) in enumerate(edges[:3]):
            u = (pos[i] - pos[j]) / L[k]
            np.testing.assert_allclose(blk.vals[k], sign * np.concatenate([u, -u]), rtol=0, atol=1e-15)
        assert np.all(blk.vals[3] == 0)  # no direction is preferred
    assert lo.members is not hi.members and lo.cols is not hi.cols  # separate rows for each block


def test_ground_block_on_a_curved_terrain_against_finite_differences() -> None:
    from larkit.constraints.ground import ground_block

    step = Step(0.3, 1.0, (0.6, 0.8), ramp=0.5)
    rng = np.random.default_rng(5)
    pos = rng.uniform(0, 2, size=(7, 3))
    for terrain in (None, Slope((0.1, -0.2), -0.5), step):
        blk = ground_block(pos, terrain)
        h = np.zeros(7) if terrain is None else terrain.height(pos[:, :2])
        np.testing.assert_allclose(blk.values, pos[:, 2] - h, rtol=0, atol=1e-15)
        assert blk.members.tolist() == [[v, -1, -1] for v in range(7)]
        assert blk.cols.tolist() == [[3 * v, 3 * v + 1, 3 * v + 2] for v in range(7)]
        for k in range(3):
            d = np.zeros(3)
            d[k] = 1e-6
            fd = (ground_block(pos + d, terrain).values - ground_block(pos - d, terrain).values) / 2e-6
            np.testing.assert_allclose(blk.vals[:, k], fd, atol=1e-8)
    flat = ground_block(pos, None)
    assert flat.values is not pos[:, 2] and not np.shares_memory(flat.values, pos)


def test_every_kind_has_its_documented_members_and_name() -> None:
    from larkit.constraints import ConstraintSet

    robot = random_robot(1)
    opts = ConstraintOptions(min_angle=0.1, obstacles=OBSTACLES)
    cs = evaluate_constraints(robot, robot.positions, opts)
    assert isinstance(cs, ConstraintSet) and len(cs) == cs.values.shape[0]
    e = robot.edges

    def name(k: int) -> str:
        return f"{k} ({e[k, 0]}-{e[k, 1]})"

    seen = set()
    for i in range(len(cs)):
        kind = ConstraintKind(int(cs.kind[i]))
        a, b, c = (int(v) for v in cs.members[i])
        seen.add(kind)
        want = {
            ConstraintKind.MIN_LENGTH: f"min length actuator {name(a)}",
            ConstraintKind.MAX_LENGTH: f"max length actuator {name(a)}",
            ConstraintKind.CLEARANCE: f"clearance actuators {name(a)} and {name(b)}",
            ConstraintKind.GROUND: f"ground vertex {a}",
            ConstraintKind.OBSTACLE: f"obstacle {b} actuator {name(a)}",
            ConstraintKind.ANGLE: f"angle at vertex {a} between actuators {name(b)} and {name(c)}",
        }[kind]
        assert cs.describe(i) == want
        if kind in (ConstraintKind.MIN_LENGTH, ConstraintKind.MAX_LENGTH, ConstraintKind.GROUND):
            assert (b, c) == (-1, -1)
        if kind in (ConstraintKind.CLEARANCE, ConstraintKind.OBSTACLE):
            assert c == -1 and b >= 0
        if kind is ConstraintKind.CLEARANCE:
            assert not set(e[a]) & set(e[b]) and a < b
    assert seen == set(ConstraintKind) - {ConstraintKind.FORCE}
    bare = type(cs)(cs.values, cs.jacobian, cs.kind, cs.members)  # no edges: indices only
    i = int(cs.of_kind(ConstraintKind.CLEARANCE)[0])
    a, b = (int(v) for v in cs.members[i, :2])
    assert bare.describe(i) == f"clearance actuators {a} and {b}"


def test_violated_and_min_by_kind_against_the_values() -> None:
    robot = random_robot(2)
    cs = evaluate_constraints(robot, robot.positions, ConstraintOptions(obstacles=OBSTACLES))
    for atol in (0.0, 0.05):
        np.testing.assert_array_equal(cs.violated(atol), [i for i in range(len(cs)) if cs.values[i] < -atol])
    assert cs.violated().size  # the random robot breaks some limits
    mins = cs.min_by_kind()
    assert set(mins) == {ConstraintKind(int(k)) for k in np.unique(cs.kind)}
    for kind, (value, row) in mins.items():
        rows = [i for i in range(len(cs)) if cs.kind[i] == int(kind)]
        assert cs.kind[row] == int(kind) and value == min(cs.values[i] for i in rows) == cs.values[row]
        np.testing.assert_array_equal(cs.of_kind(kind), rows)


# ---- segment distance: closest points, normals, degenerate segments -------------------------


def brute_segment_distance(p, q, r, w, k: int = 201) -> float:
    g = np.linspace(0, 1, k)
    P = p + g[:, None] * (q - p)
    Q = r + g[:, None] * (w - r)
    return float(np.sqrt(((P[:, None] - Q[None]) ** 2).sum(-1).min()))


@pytest.mark.parametrize("seed", range(2))
def test_segment_closest_points_normals_and_distance_against_brute_force(seed: int) -> None:
    from larkit.constraints.segments import segment_distance

    rng = np.random.default_rng(seed)
    k = 40
    p, q, r, w = (rng.uniform(-1, 1, size=(k, 3)) for _ in range(4))
    q[:5] = p[:5]  # point against segment
    w[5:10] = r[5:10]  # segment against point
    w[10:15] = r[10:15] + 0.7 * (q[10:15] - p[10:15])  # parallel
    sd = segment_distance(p, q, r, w)
    for i in range(k):
        assert sd.distance[i] <= brute_segment_distance(p[i], q[i], r[i], w[i]) + 1e-12
        assert sd.distance[i] >= brute_segment_distance(p[i], q[i], r[i], w[i]) - 1.5e-2
    assert np.all((sd.s >= 0) & (sd.s <= 1) & (sd.t >= 0) & (sd.t <= 1))
    P = p + sd.s[:, None] * (q - p)
    Q = r + sd.t[:, None] * (w - r)
    np.testing.assert_allclose(np.linalg.norm(P - Q, axis=1), sd.distance, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sd.normal, (P - Q) / sd.distance[:, None], rtol=0, atol=1e-12)
    assert np.all(sd.s[:5] == 0) and np.all(sd.t[5:10] == 0)  # a point's parameter is 0
    # integer input is the same geometry
    ip = [np.round(10 * v).astype(np.int64) for v in (p, q, r, w)]
    si, sf = segment_distance(*ip), segment_distance(*(v.astype(float) for v in ip))
    np.testing.assert_array_equal(si.distance, sf.distance)


def test_segment_normals_where_the_distance_is_zero() -> None:
    from larkit.constraints.segments import _unit_perpendicular, segment_distance

    def one(p, q, r, w):
        return segment_distance(*(np.asarray(v, dtype=float)[None] for v in (p, q, r, w)))

    cross = one([0, 0, 0], [2, 0, 0], [1, -1, 0], [1, 1, 0])  # crossing: along d1 x d2 = +z
    assert cross.distance[0] == 0
    np.testing.assert_allclose(cross.normal[0], [0, 0, 1], atol=1e-15)
    flip = one([0, 0, 0], [2, 0, 0], [1, 1, 0], [1, -1, 0])
    np.testing.assert_allclose(flip.normal[0], [0, 0, -1], atol=1e-15)
    for p, q, r, w, along in (
        ([0, 0, 0], [2, 0, 0], [1, 0, 0], [3, 0, 0], [1, 0, 0]),  # collinear overlap
        ([0, 1, 0], [0, 1, 0], [0, 0, 0], [0, 3, 0], [0, 1, 0]),  # the first is a point on the second
        ([0, 0, 0], [0, 0, 2], [0, 0, 1], [0, 0, 1], [0, 0, 1]),  # the second is a point on the first
    ):
        sd = one(p, q, r, w)
        assert np.linalg.norm(sd.normal[0]) == pytest.approx(1.0, abs=1e-15)
        assert sd.distance[0] == 0
        assert abs(sd.normal[0] @ np.asarray(along, float)) < 1e-15  # normal to the segment
    # rows whose smallest component is in different columns; (0, 0, 1) x e_x has norm exactly 1
    v = np.array([[1.0, 1, 0], [0, 0, 5], [3, 0, 0], [0, -2, 0], [0, 0, 1], [1, 2, 3], [0, 0, 0]])
    u = _unit_perpendicular(v)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(np.einsum("ij,ij->i", u, v), 0.0, atol=1e-15)


def counting(fn):
    calls: list[int] = []

    def g(items: np.ndarray, t: np.ndarray) -> np.ndarray:
        calls.append(t.size)
        return fn(items, t)

    return g, calls


def test_bisection_exactly_at_the_floor_is_proven_not_violated() -> None:
    """g = floor everywhere with l = 0: its bound equals the floor, which proves it ('>= floor')."""
    g, calls = counting(lambda items, t: np.zeros(t.size))
    r = lipschitz_bisect(g, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), 6)
    assert not r.violated.any() and not r.uncertified.any()
    assert np.all(np.isinf(r.t_bad)) and np.all(r.bound == 0.0)
    assert sum(calls) == 0  # proven at depth 0


def test_bisection_default_prunes_and_a_violation_at_the_start_needs_no_sample() -> None:
    c, b, w, phi = np.array([0.2]), np.array([0.5]), np.array([9.0]), np.array([0.0])
    k = np.zeros(1, dtype=int)
    g_def, calls_def = counting(make_g(c, b, w, phi))
    g_off, calls_off = counting(make_g(c, b, w, phi))
    g0, g1 = make_g(c, b, w, phi)(k, np.zeros(1)), make_g(c, b, w, phi)(k, np.ones(1))
    lipschitz_bisect(g_def, b * w, g0, g1, np.zeros(1), 12)
    lipschitz_bisect(g_off, b * w, g0, g1, np.zeros(1), 12, prune=False)
    assert sum(calls_def) < sum(calls_off)  # the default prunes
    g, calls = counting(lambda items, t: np.full(t.size, 1.0))
    r = lipschitz_bisect(g, np.ones(1), np.array([-0.1]), np.array([1.0]), np.zeros(1), 12)
    assert r.violated[0] and r.t_bad[0] == 0.0
    assert sum(calls) == 0  # nothing after the first violating sample (t = 0) is refined


def test_bisection_resolution_only_tightens_within_its_band(monkeypatch: pytest.MonkeyPatch) -> None:
    """A resolution wider than every gap closes intervals as soon as they are proven (the same
    samples as proof alone); past MAX_INTERVALS open intervals refinement is proof alone too."""
    import larkit.constraints.bisection as bis

    c, b, w, phi = wave(6, 40)
    k = np.arange(6)
    g0, g1 = make_g(c, b, w, phi)(k, np.zeros(6)), make_g(c, b, w, phi)(k, np.ones(6))
    floor = np.full(6, -5.0)

    def run(resolution: float) -> tuple[list[int], object]:
        g, calls = counting(make_g(c, b, w, phi))
        return calls, bis.lipschitz_bisect(g, b * w, g0, g1, floor, 16, resolution=resolution)

    proof, _ = run(np.inf)
    wide, _ = run(100.0)
    tight, r_tight = run(1e-4)
    assert wide == proof and sum(tight) > sum(proof)
    monkeypatch.setattr(bis, "MAX_INTERVALS", 0)
    capped, r_capped = run(1e-4)
    assert capped == proof
    assert np.all(r_capped.bound <= r_tight.bound + 1e-15)  # less refinement: a looser (still valid) bound


def test_bisection_of_no_items() -> None:
    g, calls = counting(lambda items, t: t)
    e = np.zeros(0)
    r = lipschitz_bisect(g, e, e, e, e, 8, resolution=1e-3)
    assert r.bound.shape == r.best.shape == r.violated.shape == r.uncertified.shape == (0,)
    assert sum(calls) == 0


def test_bisection_sample_exactly_at_the_floor_and_unmet_resolution_are_not_failures() -> None:
    # g = |t - 1/2| touches the floor 0 at the midpoint sample; with l = 2 nothing near it is proven
    g, _ = counting(lambda items, t: np.abs(t - 0.5))
    one = np.full(1, 0.5)
    r = lipschitz_bisect(g, np.array([2.0]), one, one, np.zeros(1), 6)
    assert not r.violated[0] and r.uncertified[0]  # touching is not violating; unproven near the touch
    # a resolution that max_depth cannot reach leaves a proven item proven
    c, b, w, phi = wave(4, 41)
    k = np.arange(4)
    g, _ = counting(make_g(c, b, w, phi))
    r = lipschitz_bisect(g, b * w, g(k, np.zeros(4)), g(k, np.ones(4)), np.full(4, -5.0), 3, resolution=1e-9)
    assert not r.uncertified.any() and not r.violated.any() and np.all(np.isinf(r.t_bad))
