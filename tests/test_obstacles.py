"""Obstacle constraints: exact segment-box and segment-cylinder distances against brute force,
gradients against finite differences, the broad phase against all pairs, and the step."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from larkit.constraints import ConstraintKind, ConstraintOptions, evaluate_constraints
from larkit.constraints.obstacles import Box, Cylinder, obstacle_block, segment_obstacle_distance
from larkit.errors import InputError
from larkit.kinematics import centre_of_mass, com_matrix
from larkit.locomotion.contacts import contact_rows, contact_vertices
from larkit.objectives import MinRate
from larkit.robots import get_robot
from larkit.step import next_config


def point_distance(p: np.ndarray, obstacle) -> np.ndarray:
    """Distance from points ``(k, 3)`` to the solid, written from its definition (independent)."""
    if isinstance(obstacle, Box):
        c, s = np.cos(obstacle.yaw), np.sin(obstacle.yaw)
        d = p - np.asarray(obstacle.center)
        local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
        e = 0.5 * np.asarray(obstacle.size)
        return np.linalg.norm(np.maximum(np.abs(local) - e, 0.0), axis=1)
    r = np.hypot(p[:, 0] - obstacle.center[0], p[:, 1] - obstacle.center[1])
    dr = np.maximum(r - obstacle.radius, 0.0)
    dz = np.maximum(np.maximum(obstacle.z_lo - p[:, 2], p[:, 2] - obstacle.z_hi), 0.0)
    return np.hypot(dr, dz)


def brute(a: np.ndarray, b: np.ndarray, obstacle) -> float:
    """Dense sampling, then Brent's bounded search around the best sample (the distance is convex in t)."""
    t = np.linspace(0.0, 1.0, 4001)
    d = point_distance(a + t[:, None] * (b - a), obstacle)
    k = int(np.argmin(d))
    lo, hi = t[max(k - 1, 0)], t[min(k + 1, t.size - 1)]
    res = minimize_scalar(
        lambda s: float(point_distance((a + s * (b - a))[None], obstacle)[0]),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-13},
    )
    return float(min(d[k], res.fun))


def random_obstacle(rng: np.random.Generator, k: int):
    if k % 2:
        return Box(tuple(rng.normal(size=3)), tuple(rng.uniform(0.1, 2.0, 3)), float(rng.uniform(-3, 3)))
    z = float(rng.normal())
    return Cylinder(tuple(rng.normal(size=2)), float(rng.uniform(0.1, 1.0)), z, z + float(rng.uniform(0.1, 2.0)))


def random_segment(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray]:
    a = 2.0 * rng.normal(size=3)
    kind = k % 5
    if kind == 0:  # vertical: parallel to the cylinder axis and to box faces
        return a, a + np.array([0.0, 0.0, rng.uniform(0.2, 2.0)])
    if kind == 1:  # horizontal
        return a, a + np.array([rng.normal(), rng.normal(), 0.0])
    if kind == 2:  # a point
        return a, a.copy()
    return a, 2.0 * rng.normal(size=3)


@pytest.mark.parametrize("seed", range(4))
def test_distance_agrees_with_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for k in range(150):
        obstacle = random_obstacle(rng, k)
        a, b = random_segment(rng, k)
        got = segment_obstacle_distance(a[None], b[None], obstacle)
        ref = brute(a, b, obstacle)
        scale = 1.0 + float(np.linalg.norm(b - a))
        assert abs(got.distance[0] - ref) <= 1e-9 * scale, (seed, k, obstacle, a, b, got.distance[0], ref)
        # the reported closest point is at the reported distance (the value is attained)
        p = a + got.t[0] * (b - a)
        assert point_distance(p[None], obstacle)[0] == pytest.approx(got.distance[0], abs=1e-12)


def test_hand_cases() -> None:
    box = Box((0.0, 0.0, 0.5), (2.0, 1.0, 1.0), 0.0)
    seg = np.array([[[-3.0, 1.5, 0.5], [3.0, 1.5, 0.5]]])  # parallel to a face, 1 m beside it
    assert segment_obstacle_distance(seg[:, 0], seg[:, 1], box).distance[0] == pytest.approx(1.0)
    seg = np.array([[[2.0, 1.5, 2.0], [5.0, 5.0, 5.0]]])  # nearest to the corner (1, 0.5, 1)
    assert segment_obstacle_distance(seg[:, 0], seg[:, 1], box).distance[0] == pytest.approx(np.sqrt(3.0))
    yawed = Box((0.0, 0.0, 0.0), (2.0, 2.0, 2.0), np.pi / 4)  # corner on the x axis at sqrt(2)
    d = segment_obstacle_distance(np.array([[3.0, -1.0, 0.0]]), np.array([[3.0, 1.0, 0.0]]), yawed)
    assert d.distance[0] == pytest.approx(3.0 - np.sqrt(2.0))
    cyl = Cylinder((0.0, 0.0), 0.5, 0.0, 1.0)
    d = segment_obstacle_distance(np.array([[2.0, -1.0, 0.5]]), np.array([[2.0, 1.0, 0.5]]), cyl)
    assert d.distance[0] == pytest.approx(1.5)
    d = segment_obstacle_distance(np.array([[-1.0, 0.0, 3.0]]), np.array([[1.0, 0.0, 3.0]]), cyl)
    assert d.distance[0] == pytest.approx(2.0)  # over the top
    d = segment_obstacle_distance(np.array([[-1.0, 0.0, 0.5]]), np.array([[1.0, 0.0, 0.5]]), cyl)
    assert d.distance[0] == 0.0  # through it


def test_gradient_matches_finite_differences() -> None:
    rng = np.random.default_rng(10)
    h = 1e-6
    checked = 0
    for k in range(50):
        obstacle = random_obstacle(rng, k)
        a, b = random_segment(rng, k + 3)  # skip the point segments (k % 5 == 2 shifted)
        got = segment_obstacle_distance(a[None], b[None], obstacle)
        if got.distance[0] < 1e-3:
            continue  # touching: d is not differentiable there
        x = np.concatenate([a, b])
        fd = np.zeros(6)
        for i in range(6):
            e = np.zeros(6)
            e[i] = h
            xp, xm = x + e, x - e
            fd[i] = (
                segment_obstacle_distance(xp[None, :3], xp[None, 3:], obstacle).distance[0]
                - segment_obstacle_distance(xm[None, :3], xm[None, 3:], obstacle).distance[0]
            ) / (2 * h)
        np.testing.assert_allclose(got.gradient()[0], fd, atol=2e-5)
        checked += 1
    assert checked > 25


def test_broad_phase_drops_no_close_pair() -> None:
    rng = np.random.default_rng(5)
    robot = get_robot("pyramid34")
    obstacles = tuple(random_obstacle(rng, k) for k in range(6))
    obstacles = tuple(
        Box((o.center[0] + 2, o.center[1] + 1.5, o.center[2]), o.size, o.yaw) if isinstance(o, Box) else o
        for o in obstacles
    )
    pos = robot.positions + 0.05 * rng.normal(size=robot.positions.shape)
    full = obstacle_block(pos, robot.edges, obstacles, robot.limits.diameter)  # every pair
    assert full.values.shape[0] == robot.n_edges * len(obstacles)
    for within in (0.05, 0.3, 1.0):
        near = obstacle_block(pos, robot.edges, obstacles, robot.limits.diameter, within)
        want = {tuple(m[:2]) for m, v in zip(full.members, full.values, strict=True) if v < within}
        assert {tuple(m[:2]) for m in near.members} == want


def test_constraint_set_rows_and_describe() -> None:
    robot = get_robot("octahedron")
    box = Box((2.0, 0.3, 0.5), (0.4, 2.0, 1.0))
    cs = evaluate_constraints(robot, robot.positions, ConstraintOptions(obstacles=(box,)))
    rows = cs.of_kind(ConstraintKind.OBSTACLE)
    assert rows.size == robot.n_edges
    e = robot.edges[cs.members[rows, 0]]
    ref = [brute(robot.positions[i], robot.positions[j], box) - robot.limits.diameter / 2 for i, j in e]
    np.testing.assert_allclose(cs.values[rows], ref, atol=1e-9)
    assert cs.describe(int(rows[0])).startswith("obstacle 0 actuator")


def test_bad_obstacles() -> None:
    with pytest.raises(InputError, match="size"):
        Box((0, 0, 0), (1, 0, 1))
    with pytest.raises(InputError, match="radius"):
        Cylinder((0, 0), -1.0, 0.0, 1.0)
    with pytest.raises(InputError, match="finite"):
        Box((0, float("nan"), 0), (1, 1, 1))


def test_step_stops_at_a_wall() -> None:
    """Drive the octahedron's centre of mass into a wall: every step is feasible and the
    actuators keep diameter/2 from the wall, certified along each step."""
    robot = get_robot("octahedron")
    pos = robot.positions.copy()
    wall = Box((1.6, 0.3, 0.5), (0.2, 3.0, 1.0))
    opts = ConstraintOptions(obstacles=(wall,))
    contacts = contact_vertices(pos, None)
    Mxy = com_matrix(robot.masses)[:2]
    import scipy.sparse as sp

    stopped = False
    for _ in range(40):
        A = sp.vstack([contact_rows(robot.n_vertices, contacts), Mxy], format="csr")
        b = np.concatenate([np.zeros(3 * contacts.size), [0.3, 0.0]])
        res = next_config(robot, pos, MinRate(), 0.1, A_eq=A, b_eq=b, constraints=opts)
        if not res.ok:
            stopped = True
            assert any("obstacle" in s for s in res.involved)
            break
        # between the two configurations, sampled finely: never closer than diameter/2
        t = np.linspace(0.0, 1.0, 201)
        for s in np.linspace(0, 1, 11):
            p = pos + s * (res.positions - pos)
            d = [point_distance(p[i] + t[:, None] * (p[j] - p[i]), wall).min() for i, j in robot.edges]
            assert min(d) >= robot.limits.diameter / 2 - 1e-9
        pos = res.positions
    assert stopped
    assert centre_of_mass(pos, robot.masses)[0] < 1.5
