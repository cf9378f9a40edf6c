"""Statics (issue 15, items 2 and 5): hand cases, a second formulation, invariances."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from larkit.errors import InputError, NotRigidError
from larkit.kinematics import rigidity_matrix
from larkit.model import ActuatorLimits, Robot
from larkit.robots import get_robot, octet_lattice
from larkit.statics import joint_loads, solve_statics
from larkit.statics.equilibrium import DENSE_LIMIT
from larkit.statics.sensitivity import functional_gradient, statics_jacobians

G = 9.81


def _tripod(h: float = 1.2, mass_top: float = 3.0) -> Robot:
    """A tetrahedron standing on its base triangle: apex above the base's centroid."""
    r = 1.0
    base = [[r * np.cos(a), r * np.sin(a), 0.0] for a in (0.0, 2 * np.pi / 3, 4 * np.pi / 3)]
    pos = np.array([*base, [0.0, 0.0, h]])
    edges = np.array([[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]])
    lim = ActuatorLimits(0.1, 5.0, 0.01, max_compression=100.0, max_tension=50.0)
    return Robot("tripod", pos, edges, lim, np.array([1.0, 1.0, 1.0, mass_top]))


def test_tripod_by_hand() -> None:
    """Each leg of a symmetric tripod carries W / (3 cos(theta)) in compression."""
    h, m_top = 1.2, 3.0
    robot = _tripod(h, m_top)
    s = solve_statics(robot, robot.positions, [0, 1, 2])
    L = np.hypot(1.0, h)
    leg = -m_top * G / (3 * h / L)
    np.testing.assert_allclose(s.axial_force[3:], leg, rtol=1e-12)
    np.testing.assert_allclose(s.axial_force[:3], 0.0, atol=1e-9)  # both ends pinned: no strain
    fn = m_top * G / 3 + 1.0 * G
    np.testing.assert_allclose(s.normal_force, fn, rtol=1e-12)
    ft = m_top * G / 3 / h  # horizontal part of the leg's thrust, W/3 * tan(theta), tan = r/h
    np.testing.assert_allclose(s.tangential_force, ft, rtol=1e-12)
    assert s.friction_utilisation(0.5) == pytest.approx(ft / (0.5 * fn), rel=1e-12)
    assert s.min_normal_force == pytest.approx(fn)
    assert s.max_compression == pytest.approx(-leg) and s.max_tension == pytest.approx(0.0, abs=1e-9)
    assert s.compression_ratio == pytest.approx(-leg / 100.0)
    assert s.rigid and s.sigma_min > 0.1


def test_tripod_with_an_offset_load_matches_the_determinate_solve() -> None:
    """The apex with three legs is statically determinate: 3 equations, 3 leg forces."""
    robot = _tripod()
    pos = robot.positions.copy()
    pos[3] = [0.3, -0.2, 1.0]
    s = solve_statics(robot, pos, [0, 1, 2])
    dirs = (pos[3] - pos[:3]) / np.linalg.norm(pos[3] - pos[:3], axis=1)[:, None]
    # apex equilibrium: sum_k t_k * (p_foot - p_apex)/L + w = 0, tension positive
    t = np.linalg.solve(-dirs.T, -np.array([0, 0, -3.0 * G]))
    np.testing.assert_allclose(s.axial_force[3:], t, rtol=1e-10)


def test_actuator_mass_is_lumped_half_per_joint() -> None:
    robot = _tripod().with_limits(mass=0.5)
    loads = joint_loads(robot)
    # every joint of a tetrahedron meets 3 actuators: 1.5 * 0.5 kg extra
    np.testing.assert_allclose(loads[:, 2], -G * (robot.masses + 0.75))
    s = solve_statics(robot, robot.positions, [0, 1, 2])
    assert s.weight == pytest.approx(G * (robot.masses.sum() + 6 * 0.5))
    np.testing.assert_allclose(s.contact_force.sum(axis=0), [0, 0, s.weight], atol=1e-9)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    a = rng.uniform(0, 2 * np.pi)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


@pytest.mark.parametrize("name", ["octahedron", "braced-cube", "pyramid34"])
def test_rotating_about_gravity_changes_no_force(name: str) -> None:
    robot = get_robot(name)
    c = np.flatnonzero(robot.positions[:, 2] < 1e-9)
    rng = np.random.default_rng(3)
    Q = _rotation(rng)
    s0 = solve_statics(robot, robot.positions, c)
    s1 = solve_statics(robot, robot.positions @ Q.T + [2.0, -1.0, 0.0], c)
    np.testing.assert_allclose(s1.axial_force, s0.axial_force, atol=1e-9 * s0.weight)
    np.testing.assert_allclose(s1.contact_force, s0.contact_force @ Q.T, atol=1e-9 * s0.weight)


def test_uniform_stiffness_does_not_change_the_forces() -> None:
    robot = get_robot("pyramid34")
    c = np.flatnonzero(robot.positions[:, 2] < 1e-9)
    a = solve_statics(robot, robot.positions, c)
    b = solve_statics(robot.with_limits(stiffness=3.7e7), robot.positions, c)
    np.testing.assert_allclose(b.axial_force, a.axial_force, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(b.displacement * 3.7e7, a.displacement * 1e5, rtol=1e-6, atol=1e-12)


def _force_method(robot: Robot, pos: np.ndarray, contacts: np.ndarray, k: float) -> tuple[np.ndarray, np.ndarray]:
    """Second formulation: equilibrium ``R^T t + C^T lam = -w`` over (t, lam), plus the
    stiffness-weighted compatibility ``S^T diag(1/k) t = 0`` for every self-stress ``S``.

    Dense and direct: a particular solution by least squares, the self-stresses of the
    equilibrium matrix from its SVD null space, then the compatibility solve.
    """
    n = robot.n_vertices
    R = rigidity_matrix(pos, robot.edges, dense=True)
    C = np.zeros((3 * len(contacts), 3 * n))
    for a, v in enumerate(contacts):
        C[3 * a : 3 * a + 3, 3 * v : 3 * v + 3] = np.eye(3)
    w = joint_loads(robot).reshape(-1)
    # The members push a joint with -R^T t (tension positive, R's rows p_i - p_j), so with
    # the loads w on the joints and lam = -reaction the equilibrium reads R^T t + C^T lam = w
    # (the R^T t + C^T lam = -w with its w = -loads).
    E = np.hstack([R.T, C.T])
    rhs = w
    z0 = np.linalg.lstsq(E, rhs, rcond=None)[0]
    assert np.allclose(E @ z0, rhs, atol=1e-9 * np.abs(w).sum()), "load not in the range of the equilibrium matrix"
    N = scipy.linalg.null_space(E)
    m = robot.n_edges
    W = np.zeros(E.shape[1])
    W[:m] = 1.0 / k  # compatibility weighs only the actuators' flexibility; supports are rigid
    S = N[:m]
    alpha = np.linalg.lstsq(S.T @ (W[:m, None] * S), -S.T @ (W[:m] * z0[:m]), rcond=None)[0]
    z = z0 + N @ alpha
    return z[:m], -z[m:].reshape(-1, 3)


@pytest.mark.parametrize("seed", range(6))
def test_second_formulation_on_random_frameworks(seed: int) -> None:
    """Random perturbations of rigid robots on random contact sets: both methods agree."""
    rng = np.random.default_rng(seed)
    name = ["octahedron", "braced-cube", "pyramid34", "octet-2x1x1"][seed % 4]
    robot = get_robot(name).with_limits(mass=rng.uniform(0, 1), stiffness=rng.uniform(1e4, 1e6))
    robot = Robot(robot.name, robot.positions, robot.edges, robot.limits, rng.uniform(0.5, 2.0, robot.n_vertices))
    pos = robot.positions + rng.normal(scale=0.05, size=robot.positions.shape)
    low = np.argsort(pos[:, 2])
    contacts = np.sort(low[: rng.integers(3, max(4, robot.n_vertices // 3))])
    s = solve_statics(robot, pos, contacts)
    t, r = _force_method(robot, pos, contacts, robot.limits.axial_stiffness)
    scale = s.weight
    np.testing.assert_allclose(s.axial_force, t, atol=1e-8 * scale)
    np.testing.assert_allclose(s.contact_force[contacts], r, atol=1e-8 * scale)
    # and the solution is in equilibrium at every joint
    R = rigidity_matrix(pos, robot.edges)
    resid = R.T @ s.axial_force - joint_loads(robot).reshape(-1) - s.contact_force.reshape(-1)
    assert np.abs(resid).max() < 1e-9 * scale


def test_sparse_path_agrees_with_dense() -> None:
    """A lattice above the dense limit (sparse LU and Lanczos) against the dense formulas."""
    robot = octet_lattice(6, 5, 2)
    c = np.flatnonzero(robot.positions[:, 2] < 1e-9)
    assert 3 * (robot.n_vertices - len(c)) > DENSE_LIMIT
    s = solve_statics(robot, robot.positions, c)
    R = rigidity_matrix(robot.positions, robot.edges, dense=True)
    free = np.setdiff1d(np.arange(3 * robot.n_vertices), (3 * c[:, None] + np.arange(3)).ravel())
    Rf = R[:, free]
    sv = np.linalg.svd(Rf, compute_uv=False)
    assert s.sigma_min == pytest.approx(sv[-1], rel=1e-5)
    uf = np.linalg.solve(Rf.T @ Rf, joint_loads(robot).reshape(-1)[free]) / robot.limits.axial_stiffness
    np.testing.assert_allclose(s.axial_force, robot.limits.axial_stiffness * Rf @ uf, atol=1e-8 * s.weight)


def test_not_rigid_is_said_clearly() -> None:
    robot = get_robot("fig2-nonrigid")
    c = np.argsort(robot.positions[:, 2])[:1]
    with pytest.raises(NotRigidError, match="not infinitesimally rigid"):
        solve_statics(robot, robot.positions, c)
    s = solve_statics(robot, robot.positions, c, on_flexible="nan")
    assert not s.rigid and s.sigma_min < 1e-6 and np.isnan(s.axial_force).all()
    tetra = get_robot("tetrahedron")
    with pytest.raises(NotRigidError):  # two feet: it can topple about the line through them
        solve_statics(tetra, tetra.positions, [0, 1])


def test_near_singular_forces_grow_like_one_over_sigma() -> None:
    """Flattening the tripod's apex towards its base: sigma -> 0 and the legs' force ~ 1/sigma."""
    robot = _tripod()
    out = []
    for h in (0.4, 0.1, 0.025):
        pos = robot.positions.copy()
        pos[3, 2] = h
        s = solve_statics(robot, pos, [0, 1, 2])
        out.append((s.sigma_min, s.max_compression))
    sig, comp = np.array(out).T
    assert np.all(np.diff(sig) < 0) and np.all(np.diff(comp) > 0)
    np.testing.assert_allclose(comp * sig, comp[0] * sig[0], rtol=0.1)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"contacts": [0, 9]}, "contacts: vertex 9 does not exist"),
        ({"contacts": [0.5]}, "contacts: expected vertex indices"),
        ({"gravity": float("nan")}, "gravity"),
        ({"on_flexible": "ignore"}, "on_flexible"),
        ({"positions": np.full((4, 3), np.nan)}, "positions"),
    ],
)
def test_bad_input(kwargs: dict, message: str) -> None:
    robot = _tripod()
    args = {"positions": robot.positions, "contacts": [0, 1, 2], **kwargs}
    with pytest.raises(InputError, match=message):
        solve_statics(robot, args.pop("positions"), args.pop("contacts"), **args)


def test_friction_utilisation_refuses_a_bad_mu() -> None:
    robot = _tripod()
    s = solve_statics(robot, robot.positions, [0, 1, 2])
    with pytest.raises(InputError, match="mu"):
        s.friction_utilisation(0.0)


@pytest.mark.parametrize("seed", range(4))
def test_linearisation_against_finite_differences(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    robot = get_robot(["tetrahedron", "octahedron", "braced-cube", "pyramid34"][seed]).with_limits(mass=0.3)
    pos = robot.positions + rng.normal(scale=0.03, size=robot.positions.shape)
    contacts = np.sort(np.argsort(pos[:, 2])[: max(3, robot.n_vertices // 4)])
    s = solve_statics(robot, pos, contacts)
    dt, dr = statics_jacobians(robot, pos, s)
    for _ in range(3):
        v = rng.normal(size=pos.shape)
        h = 1e-6
        sp_ = solve_statics(robot, pos + h * v, contacts)
        sm = solve_statics(robot, pos - h * v, contacts)
        fd_t = (sp_.axial_force - sm.axial_force) / (2 * h)
        fd_r = (sp_.contact_force[contacts] - sm.contact_force[contacts]).reshape(-1) / (2 * h)
        scale = np.abs(fd_t).max() + s.weight
        np.testing.assert_allclose(dt @ v.reshape(-1), fd_t, atol=1e-5 * scale)
        np.testing.assert_allclose(dr @ v.reshape(-1), fd_r, atol=1e-5 * scale)
    # a combined functional equals the same combination of the Jacobians
    Ft = rng.normal(size=(2, robot.n_edges))
    Fr = rng.normal(size=(2, 3 * len(contacts)))
    np.testing.assert_allclose(functional_gradient(robot, pos, s, Ft, Fr), Ft @ dt + Fr @ dr, atol=1e-8 * scale)


@pytest.mark.parametrize("shear", [0.5, 1.2])
def test_unilateral_contacts_only_push(shear: float) -> None:
    """Leaning pyramid34: the pinned model pulls on the far feet; the unilateral model
    releases them, and what is left is an equilibrium with every contact pushing."""
    robot = get_robot("pyramid34")
    pos = robot.positions.copy()
    c = np.flatnonzero(pos[:, 2] < 1e-9)
    pos[:, 0] += shear * pos[:, 2]
    pinned = solve_statics(robot, pos, c)
    uni = solve_statics(robot, pos, c, contact_model="unilateral")
    assert uni.contact_model == "unilateral"
    if pinned.min_normal_force >= 0:
        assert uni.lifted.size == 0
        np.testing.assert_allclose(uni.axial_force, pinned.axial_force)
        return
    assert uni.lifted.size and uni.min_normal_force >= 0
    assert set(uni.lifted) | set(uni.contacts) == set(c) and not set(uni.lifted) & set(uni.contacts)
    np.testing.assert_array_equal(uni.contact_force[uni.lifted], 0.0)
    R = rigidity_matrix(pos, robot.edges)
    resid = R.T @ uni.axial_force - joint_loads(robot).reshape(-1) - uni.contact_force.reshape(-1)
    assert np.abs(resid).max() < 1e-9 * uni.weight
    # the same as pinning only the contacts that push
    again = solve_statics(robot, pos, uni.contacts)
    np.testing.assert_allclose(again.axial_force, uni.axial_force, atol=1e-9 * uni.weight)


def test_unilateral_tips_when_the_com_leaves_the_support() -> None:
    """Shear 2: the CoM (x 3.49 m at y 1.15 m) is past the base triangle's edge (x 3.33 m)."""
    robot = get_robot("pyramid34")
    pos = robot.positions.copy()
    c = np.flatnonzero(pos[:, 2] < 1e-9)
    pos[:, 0] += 2.0 * pos[:, 2]
    with pytest.raises(NotRigidError, match="tips"):
        solve_statics(robot, pos, c, contact_model="unilateral")
    assert solve_statics(robot, pos, c).min_normal_force < 0  # pinned, it pulls


@pytest.mark.parametrize("name", ["pyramid34", "octet-6x5x2"])
def test_without_sigma_the_forces_are_the_same(name: str) -> None:
    robot = get_robot(name)
    c = np.flatnonzero(robot.positions[:, 2] < 1e-9)
    a = solve_statics(robot, robot.positions, c)
    b = solve_statics(robot, robot.positions, c, sigma=False)
    assert b.rigid and np.isnan(b.sigma_min) and a.sigma_min > 0
    np.testing.assert_allclose(b.axial_force, a.axial_force, rtol=1e-10, atol=1e-10 * a.weight)
    flex = get_robot("tetrahedron")
    with pytest.raises(NotRigidError):
        solve_statics(flex, flex.positions, [0, 1], sigma=False)
