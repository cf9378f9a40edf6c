"""Self-stress feasibility (issue 15 item 2, last point): hand cases and a second solver."""

from __future__ import annotations

import numpy as np
import pytest

from larkit.kinematics import rigidity_matrix
from larkit.robots import get_robot
from larkit.statics import carriable, joint_loads, solve_statics
from test_statics import G, _tripod


def _check_solution(robot, pos, contacts, res, mu: float) -> None:
    """The returned forces are an equilibrium inside the friction cones and the ratio."""
    R = rigidity_matrix(pos, robot.edges)
    resid = R.T @ res.axial_force - joint_loads(robot).reshape(-1) - res.contact_force.reshape(-1)
    W = -joint_loads(robot).sum()
    assert np.abs(resid).max() < 1e-6 * W
    f = res.contact_force[contacts]
    assert np.all(np.hypot(f[:, 0], f[:, 1]) <= mu * f[:, 2] + 1e-6 * W)
    lim = robot.limits
    if lim.max_tension is not None:
        assert res.axial_force.max() <= res.load_ratio * lim.max_tension + 1e-6 * W
    if lim.max_compression is not None:
        assert -res.axial_force.min() <= res.load_ratio * lim.max_compression + 1e-6 * W


def test_tripod_slides_elastically_but_a_base_tension_holds_it() -> None:
    """On ice (mu = 0.01) the elastic tripod slides; tension in the base ring cancels the
    legs' outward thrust H = W/3 tan(theta) at each foot: T = (H - mu f_n) / sqrt(3)."""
    robot = _tripod(h=1.2, mass_top=3.0)
    s = solve_statics(robot, robot.positions, [0, 1, 2])
    assert s.friction_utilisation(0.01) > 1
    mu = 0.01
    res = carriable(robot, robot.positions, [0, 1, 2], mu=mu)
    assert res.feasible
    _check_solution(robot, robot.positions, np.array([0, 1, 2]), res, mu)
    # legs are determinate: the best ratio is the legs' compression over its limit
    assert res.load_ratio == pytest.approx(s.compression_ratio, rel=1e-6)
    # a weak base ring (1 N) cannot hold it: the ratio is the ring's tension over 1 N
    weak = robot.with_limits(max_tension=1.0)
    res = carriable(weak, robot.positions, [0, 1, 2], mu=mu)
    H = 3.0 * G / 3 / 1.2
    fn = 3.0 * G / 3 + 1.0 * G
    assert not res.feasible
    assert res.load_ratio == pytest.approx((H - mu * fn) / np.sqrt(3) / 1.0, rel=1e-5)


def test_no_friction_cone_holds_a_pull() -> None:
    """A robot whose only equilibria pull on the ground is not carriable: a tripod whose
    apex hangs outside its feet (centre of mass outside the support triangle)."""
    robot = _tripod()
    pos = robot.positions.copy()
    pos[3] = [3.0, 0.0, 0.5]
    res = carriable(robot, pos, [0, 1, 2], mu=0.5)
    assert not res.feasible and np.isinf(res.load_ratio)
    assert solve_statics(robot, pos, [0, 1, 2]).min_normal_force < 0


def _cvxpy_ratio(robot, pos, contacts, mu: float) -> float:
    import cvxpy as cp

    R = rigidity_matrix(pos, robot.edges, dense=True)
    n, m = robot.n_vertices, robot.n_edges
    t, r, rho = cp.Variable(m), cp.Variable((len(contacts), 3)), cp.Variable()
    S = np.zeros((3 * n, 3 * len(contacts)))
    for a, v in enumerate(contacts):
        S[3 * v : 3 * v + 3, 3 * a : 3 * a + 3] = np.eye(3)
    lim = robot.limits
    cons = [R.T @ t - S @ cp.reshape(r, (3 * len(contacts),), order="C") == joint_loads(robot).reshape(-1)]
    cons += [t <= rho * lim.max_tension, -t <= rho * lim.max_compression]
    cons += [cp.norm(r[j, :2]) <= mu * r[j, 2] for j in range(len(contacts))]
    prob = cp.Problem(cp.Minimize(rho), cons)
    prob.solve(solver="CVXOPT", kktsolver="robust")
    return float(rho.value)


@pytest.mark.parametrize("seed", range(3))
def test_agrees_with_a_second_solver(seed: int) -> None:
    rng = np.random.default_rng(seed)
    robot = get_robot(["octahedron", "braced-cube", "pyramid34"][seed])
    robot = robot.with_limits(max_tension=rng.uniform(50, 200), max_compression=rng.uniform(50, 200), mass=0.2)
    pos = robot.positions + rng.normal(scale=0.03, size=robot.positions.shape)
    contacts = np.sort(np.argsort(pos[:, 2])[: max(3, robot.n_vertices // 4)])
    mu = 0.3
    res = carriable(robot, pos, contacts, mu=mu)
    _check_solution(robot, pos, contacts, res, mu)
    assert res.load_ratio == pytest.approx(_cvxpy_ratio(robot, pos, contacts, mu), rel=1e-4, abs=1e-6)
    # the elastic solution is one candidate: the optimum is no worse
    s = solve_statics(robot, pos, contacts)
    if s.friction_utilisation(mu) <= 1 and s.min_normal_force >= 0:
        assert res.load_ratio <= s.load_ratios().max() * (1 + 1e-6)
