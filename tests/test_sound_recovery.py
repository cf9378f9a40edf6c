"""The guarded recovery ladder and its sigma ascent (issue 21, locomotion/sound_recovery.py).

The ascent direction is checked against a second formulation built without the module's
code: gradients of numpy's singular values by central finite differences, and the
least-norm problem ``min ||d||^2 s.t. A d = 0, g_i . d >= 1`` solved by cvxpy.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
import scipy.sparse as sp

from larkit.locomotion.recovery import HOLD_STEPS, LEVELS, RecoveryState, after_step, attempts
from larkit.locomotion.sound_recovery import SOUND_HOLD_STEPS, SOUND_LEVELS, ascent_direction, ladder
from larkit.robots import get_robot
from larkit.tolerances import TOL


def dense_R(p: np.ndarray, edges: np.ndarray) -> np.ndarray:
    R = np.zeros((len(edges), p.size))
    for k, (i, j) in enumerate(edges):
        d = (p[i] - p[j]) / np.linalg.norm(p[i] - p[j])
        R[k, 3 * i : 3 * i + 3] = d
        R[k, 3 * j : 3 * j + 3] = -d
    return R


def _svals(p: np.ndarray, edges: np.ndarray) -> np.ndarray:
    return np.linalg.svd(dense_R(p, edges), compute_uv=False)


def _random_framework(rng: np.random.Generator, n: int = 9, k: int = 5):
    p = rng.standard_normal((n, 3))
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    edges = {tuple(sorted((i, int(j)))) for i in range(n) for j in np.argsort(d[i])[1 : k + 1]}
    return p, np.array(sorted(edges))


def _held(n: int, vertices: list[int]) -> np.ndarray:
    A = np.zeros((3 * len(vertices), 3 * n))
    for r, v in enumerate(vertices):
        A[3 * r : 3 * r + 3, 3 * v : 3 * v + 3] = np.eye(3)
    return A


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("floor_scale", [1.0, 0.05])
def test_ascent_direction_is_the_least_norm_raise_of_every_low_singular_value(seed, floor_scale):
    """Against finite-difference gradients of numpy's singular values (of R and of H = [R; C])
    and cvxpy's least-norm QP. ``floor_scale`` 1: the floor at sigma(R); 0.05: far below it."""
    rng = np.random.default_rng(seed)
    p, edges = _random_framework(rng)
    n = p.shape[0]
    C = _held(n, [0, 1, 2])

    def svals_R(q):
        return _svals(q, edges)[: 3 * n - 6]

    def svals_H(q):
        return np.linalg.svd(np.vstack([dense_R(q, edges), C]), compute_uv=False)[: 3 * n]

    sR, sH = svals_R(p), svals_H(p)
    if min(sR[-1], sH[-1]) < 1e-4:
        pytest.fail(f"seed {seed}: the random framework is not rigid enough to test")
    floor = floor_scale * sR[-1]
    cap = TOL.sigma_cluster * max(min(sR[-1], sH[-1]), floor)
    low_R, low_H = np.flatnonzero(sR < cap), np.flatnonzero(sH < cap)
    # three held vertices and a centre-of-mass-like row: the equalities the ascent must keep
    A = np.vstack([C, np.tile(np.eye(3)[:2], n) / n])
    d, sig = ascent_direction(p, edges, sp.csr_matrix(dense_R(p, edges)), sp.csr_matrix(A), floor)
    assert sig == pytest.approx(sR[-1], rel=1e-9)
    assert np.linalg.norm(d) == pytest.approx(1.0)
    assert np.abs(A @ d).max() < 1e-10

    # second formulation: finite-difference gradients of numpy's singular values, cvxpy's QP
    def low(q):
        return np.concatenate([svals_R(q)[low_R], svals_H(q)[low_H]])

    h = 1e-6
    G = np.zeros((low_R.size + low_H.size, p.size))
    for c in range(p.size):
        e = np.zeros(p.size)
        e[c] = h
        G[:, c] = (low(p + e.reshape(p.shape)) - low(p - e.reshape(p.shape))) / (2 * h)
    z = cp.Variable(p.size)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(z)), [A @ z == 0, G @ z >= 1])
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == "optimal"
    expect = z.value / np.linalg.norm(z.value)
    assert np.allclose(d, expect, atol=1e-4), np.abs(d - expect).max()
    # and each low singular value does rise along it (own SVD)
    assert np.all(low(p + 1e-5 * d.reshape(p.shape)) > low(p))


def test_ascent_direction_is_zero_when_the_equalities_leave_no_motion():
    robot = get_robot("octet-1x1x1")
    p = robot.positions
    A = sp.identity(p.size, format="csr")  # every coordinate held
    d, sig = ascent_direction(p, robot.edges, sp.csr_matrix(dense_R(p, robot.edges)), A, 0.01)
    assert np.all(d == 0) and sig == pytest.approx(_svals(p, robot.edges)[p.size - 7])


def test_the_guard_off_ladder_is_the_papers_and_the_guarded_one_inserts_the_ascent():
    assert ladder(False) == (LEVELS, HOLD_STEPS)
    levels, holds = ladder(True)
    assert (levels, holds) == (SOUND_LEVELS, SOUND_HOLD_STEPS)
    assert [a.level for a in levels] == list(range(len(levels))) and len(holds) == len(levels)
    assert levels[:3] == LEVELS[:3] and holds[:3] == HOLD_STEPS[:3]
    assert levels[3].objective == "sigma" and levels[3].speed_scale == 0.0 and levels[3].hold_com
    for a, b in zip(levels[4:], LEVELS[3:], strict=True):
        assert (a.objective, a.speed_scale, a.hold_com, a.margin) == (b.objective, b.speed_scale, b.hold_com, b.margin)
    assert holds[4:] == HOLD_STEPS[3:]
    # the state machine runs on the guarded ladder: the ascent held, then decaying through 2 and 1
    s = after_step(RecoveryState(), levels[3], holds)
    assert (s.level, s.left, s.events) == (3, holds[3], 1)
    assert attempts(s, True, levels)[0].objective == "sigma"
    for _ in range(holds[3]):
        s = after_step(s, levels[3], holds)
    assert (s.level, s.left) == (2, holds[2])


def test_an_ascent_step_raises_sigma_r_and_keeps_contacts_and_com():
    """One motion step of the ascent rung, as the controller takes it, on octet-1x1x1."""
    from larkit.kinematics import centre_of_mass
    from larkit.locomotion.contacts import contact_vertices
    from larkit.locomotion.controller import Controller, LocomotionOptions, place_robot
    from larkit.locomotion.paths import resolve_path
    from larkit.objectives import Tracking
    from larkit.step import StepOptions, next_config

    robot = get_robot("octet-1x1x1")
    p = place_robot(robot, None)
    s0 = _svals(p, robot.edges)[p.size - 7]
    contacts = contact_vertices(p, None)
    sH0 = np.linalg.svd(np.vstack([dense_R(p, robot.edges), _held(robot.n_vertices, list(contacts))]), compute_uv=False)
    floor = 0.9 * min(s0, sH0[p.size - 1])  # below both sigmas: the guard's cuts allow the step
    ctl = Controller(
        robot, resolve_path("s-curve", centre_of_mass(p, robot.masses)[:2]), LocomotionOptions(min_sigma=floor), None
    )
    A, b = ctl.equalities(p, contacts, np.zeros(2), 0.0)
    from larkit.locomotion.sound_recovery import ascent_velocity

    vel = ascent_velocity(robot, p, A, 0.2, floor)
    assert np.linalg.norm(vel) == pytest.approx(0.2)
    res = next_config(
        robot,
        p,
        Tracking(vel),
        0.1,
        A_eq=A,
        b_eq=b,
        constraints=ctl.constraints,
        options=StepOptions(min_singular_value=floor, keep_singular_value=True),
    )
    assert res.ok
    q = res.positions
    assert _svals(q, robot.edges)[p.size - 7] > s0
    assert np.abs(q[contacts] - p[contacts]).max() < 1e-9
    com0, com1 = centre_of_mass(p, robot.masses), centre_of_mass(q, robot.masses)
    assert np.abs(com1[:2] - com0[:2]).max() < 1e-3  # held to first order over a 2 cm step
