"""Statics' strength (issue 22): properties the mutants of the equilibrium solve, its
sensitivity and the carrying SOCP broke.

Every expected value is computed independently: a dense numpy formulation of the elastic
equilibrium (unit rows built here, ``numpy.linalg.solve``, ``numpy.linalg.svd``), hand
formulas for the derived quantities, finite differences for derivatives, and cvxpy for
the carrying problem's optimum.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from larkit.errors import InputError, NotRigidError, SolverError
from larkit.model import ActuatorLimits, Robot
from larkit.robots import get_robot
from larkit.statics import carriable, joint_loads, solve_statics
from larkit.statics import equilibrium as eq
from larkit.statics.equilibrium import supported_split
from larkit.statics.sensitivity import functional_gradient

G = 9.81


def unit_rows(pos: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The unit-row rigidity matrix (m, 3n), built here: row k has +d/L at i, -d/L at j."""
    m, n = len(edges), len(pos)
    R = np.zeros((m, 3 * n))
    for k, (i, j) in enumerate(edges):
        d = pos[i] - pos[j]
        d = d / np.linalg.norm(d)
        R[k, 3 * i : 3 * i + 3] = d
        R[k, 3 * j : 3 * j + 3] = -d
    return R


def dense_statics(robot: Robot, pos: np.ndarray, contacts: list[int], gravity: float = G):
    """Elastic equilibrium by dense numpy: forces, reactions (n, 3), displacement, sigma_min."""
    n = robot.n_vertices
    w = np.zeros((n, 3))
    mass = np.array(robot.masses, dtype=float)
    for i, j in robot.edges:
        mass[i] += 0.5 * (robot.limits.mass or 0.0)
        mass[j] += 0.5 * (robot.limits.mass or 0.0)
    w[:, 2] = -gravity * mass
    R = unit_rows(pos, robot.edges)
    held = np.zeros(3 * n, dtype=bool)
    for c in contacts:
        held[3 * c : 3 * c + 3] = True
    Rf, Rc = R[:, ~held], R[:, held]
    k = robot.limits.axial_stiffness
    uf = np.linalg.solve(k * Rf.T @ Rf, w.reshape(-1)[~held])
    t = k * Rf @ uf
    r = np.zeros(3 * n)
    r[held] = Rc.T @ t - w.reshape(-1)[held]
    u = np.zeros(3 * n)
    u[~held] = uf
    sigma = np.linalg.svd(Rf, compute_uv=False).min()
    return t, r.reshape(n, 3), u.reshape(n, 3), sigma, w


def wobbled(name: str, seed: int, amp: float = 0.03) -> tuple[Robot, np.ndarray, list[int]]:
    robot = get_robot(name)
    rng = np.random.default_rng(seed)
    pos = robot.positions + amp * rng.normal(size=robot.positions.shape)
    z = robot.positions[:, 2]
    contacts = np.flatnonzero(z <= z.min() + 1e-9).tolist()
    lim = robot.limits
    limits = ActuatorLimits(
        lim.min_length,
        lim.max_length,
        lim.diameter,
        rate_limit=lim.rate_limit,
        mass=0.4,
        stiffness=2.0e4,
        max_compression=30.0,
        max_tension=20.0,
    )
    masses = 0.5 + rng.random(robot.n_vertices)
    return Robot(name, pos, robot.edges, limits, masses), pos, contacts


@pytest.mark.parametrize(("name", "seed"), [("octahedron", 0), ("pyramid34", 1), ("pyramid34", 2)])
@pytest.mark.parametrize("path", ["dense", "sparse", "no-sigma"])
def test_equilibrium_against_a_dense_formulation(
    name: str, seed: int, path: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    robot, pos, contacts = wobbled(name, seed)
    if path == "sparse":
        monkeypatch.setattr(eq, "DENSE_LIMIT", 0)
    res = solve_statics(robot, pos, contacts, gravity=7.5, sigma=path != "no-sigma")
    t, r, u, sigma, w = dense_statics(robot, pos, contacts, 7.5)
    scale = float(np.abs(t).max())
    np.testing.assert_allclose(res.axial_force, t, atol=1e-9 * scale)
    np.testing.assert_allclose(res.contact_force, r, atol=1e-9 * scale)
    np.testing.assert_allclose(res.displacement, u, atol=1e-12 + 1e-9 * np.abs(u).max())
    assert res.rigid and res.contact_model == "pinned" and res.lifted.size == 0
    assert res.contacts.tolist() == sorted(contacts) and res.limits is robot.limits
    np.testing.assert_allclose(res.normals, np.tile([0, 0, 1.0], (len(contacts), 1)))
    assert res.weight == pytest.approx(-w.sum(), rel=1e-12)
    if path == "no-sigma":
        assert math.isnan(res.sigma_min)
    else:
        assert res.sigma_min == pytest.approx(sigma, rel=1e-3 if path == "sparse" else 1e-9)
    # equilibrium at every joint: R^T t = w + r
    R = unit_rows(pos, robot.edges)
    np.testing.assert_allclose(R.T @ res.axial_force, (w + res.contact_force).reshape(-1), atol=1e-9 * scale)


def test_derived_quantities_by_hand() -> None:
    """Normal and tangential reactions on tilted normals, extremes, ratios, friction use."""
    robot, pos, contacts = wobbled("pyramid34", 3)
    rng = np.random.default_rng(0)
    nrm = np.tile([0.0, 0.0, 1.0], (len(contacts), 1)) + 0.2 * rng.normal(size=(len(contacts), 3))
    res = solve_statics(robot, pos, contacts, normals=nrm)
    unit = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    np.testing.assert_allclose(res.normals, unit, atol=1e-15)
    f = res.contact_force[np.sort(contacts)]
    fn = np.sum(f * unit, axis=1)
    ft = np.linalg.norm(f - fn[:, None] * unit, axis=1)
    np.testing.assert_allclose(res.normal_force, fn, atol=1e-12)
    np.testing.assert_allclose(res.tangential_force, ft, atol=1e-12)
    assert res.min_normal_force == pytest.approx(fn.min(), abs=1e-12)
    t = res.axial_force
    assert t.min() < 0 < t.max()
    assert res.max_compression == pytest.approx(-t.min()) and res.max_tension == pytest.approx(t.max())
    assert res.compression_ratio == pytest.approx(-t.min() / 30.0)
    assert res.tension_ratio == pytest.approx(t.max() / 20.0)
    np.testing.assert_allclose(res.load_ratios(), np.where(t > 0, t / 20.0, -t / 30.0), atol=1e-15)
    mu = 0.7
    expected = max(ft[i] / (mu * fn[i]) if fn[i] > 0 else math.inf for i in range(len(fn)))
    assert res.friction_utilisation(mu) == pytest.approx(expected)
    # without limits: NaN ratios and zero load ratios; a side without a limit counts 0
    lim = robot.limits
    free = ActuatorLimits(lim.min_length, lim.max_length, lim.diameter, mass=0.4, stiffness=2.0e4)
    res2 = solve_statics(Robot("p", pos, robot.edges, free, robot.masses), pos, contacts)
    assert math.isnan(res2.compression_ratio) and math.isnan(res2.tension_ratio)
    assert np.all(res2.load_ratios() == 0.0)
    only_c = ActuatorLimits(
        lim.min_length, lim.max_length, lim.diameter, mass=0.4, stiffness=2.0e4, max_compression=30.0
    )
    res3 = solve_statics(Robot("p", pos, robot.edges, only_c, robot.masses), pos, contacts)
    np.testing.assert_allclose(res3.load_ratios(), np.where(t < 0, -t / 30.0, 0.0), atol=1e-12)


def test_a_pulling_contact_uses_infinite_friction_and_no_contacts_give_nan() -> None:
    robot, pos, contacts = wobbled("octahedron", 4)
    res = solve_statics(robot, pos, contacts)
    pulled = res.contact_force.copy()
    pulled[res.contacts[0]] = [0.1, 0.0, -1.0]  # a pull at one contact
    from dataclasses import replace

    assert replace(res, contact_force=pulled).friction_utilisation(0.5) == math.inf
    none = solve_statics(robot, pos, [], on_flexible="nan")
    assert not none.rigid and math.isnan(none.min_normal_force) and math.isnan(none.friction_utilisation(0.5))
    assert none.sigma_min == 0.0 and np.all(np.isnan(none.axial_force))


def test_joint_loads_and_supported_split_by_hand() -> None:
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    lim = ActuatorLimits(0.1, 5.0, 0.01, mass=0.6)
    robot = Robot("tri", pos, np.array([[0, 1], [1, 2]]), lim, np.array([1.0, 2.0, 3.0]))
    w = joint_loads(robot, gravity=2.0)
    np.testing.assert_allclose(w, [[0, 0, -2 * 1.3], [0, 0, -2 * 2.6], [0, 0, -2 * 3.3]])
    free, held = supported_split(3, np.array([0, 2]))
    assert held.tolist() == [0, 1, 2, 6, 7, 8] and free.tolist() == [3, 4, 5]


@pytest.mark.parametrize(
    ("contacts", "message"),
    [
        (np.array([True, False]), r"contacts: a boolean mask needs shape \(6,\)"),
        (np.array([0.0, 1.0]), "contacts: expected vertex indices, got dtype float64"),
        (np.array([-1, 2]), "contacts: vertex -1 does not exist"),
        (np.array([2, 6]), "contacts: vertex 6 does not exist"),
    ],
)
def test_bad_contacts_are_named(contacts: np.ndarray, message: str) -> None:
    robot = get_robot("octahedron")
    with pytest.raises(InputError, match=message):
        solve_statics(robot, robot.positions, contacts)


def test_contacts_as_a_mask_or_repeated_indices_are_the_same() -> None:
    robot, pos, contacts = wobbled("octahedron", 5)
    mask = np.zeros(robot.n_vertices, dtype=bool)
    mask[contacts] = True
    a = solve_statics(robot, pos, mask)
    b = solve_statics(robot, pos, np.array(contacts[::-1] + contacts[:1]))
    assert a.contacts.dtype == np.int64 and a.contacts.tolist() == b.contacts.tolist() == sorted(contacts)
    np.testing.assert_allclose(a.axial_force, b.axial_force, atol=1e-12)


def test_flexible_support_is_named_or_nan() -> None:
    robot, pos, _ = wobbled("octahedron", 6)
    with pytest.raises(NotRigidError, match=r"contacts \[0\] pinned is not infinitesimally rigid"):
        solve_statics(robot, pos, [0])
    res = solve_statics(robot, pos, [0], on_flexible="nan")
    assert not res.rigid and np.all(np.isnan(res.axial_force)) and np.all(np.isnan(res.displacement))
    assert np.all(np.isnan(res.contact_force[0])) and np.all(res.contact_force[1:] == 0.0)
    # many contacts: the message lists the first eight and says there are more
    big = get_robot("pyramid34")
    flat = big.positions.copy()
    flat[:, 1] += 0.37 * flat[:, 2]  # squashed into z = 0 (joints kept apart): a planar
    flat[:, 2] = 0.0  # framework flexes out of its plane
    flat_robot = Robot("p", flat, big.edges, big.limits, big.masses)
    with pytest.raises(NotRigidError, match=r"contacts \[0, 1, 2, 3, 4, 5, 6, 7\]\.\.\. pinned"):
        solve_statics(flat_robot, flat, [0, 1, 2, 3, 4, 5, 6, 7, 8])
    with pytest.raises(NotRigidError, match=r"contacts \[0, 1, 2\] pinned is not"):
        solve_statics(flat_robot, flat, [0, 1, 2])


@pytest.mark.parametrize("seed", range(2))
def test_reaction_gradient_against_finite_differences(seed: int) -> None:
    """``functional_gradient`` with reaction weights ``F_r`` (and force weights) against
    central differences of the re-solved equilibrium."""
    robot, pos, contacts = wobbled("pyramid34", 10 + seed)
    res = solve_statics(robot, pos, contacts)
    rng = np.random.default_rng(seed)
    c = len(res.contacts)
    F_t = rng.normal(size=(2, robot.n_edges))
    F_r = rng.normal(size=(2, 3 * c))

    def g(x: np.ndarray) -> np.ndarray:
        r = solve_statics(robot, x.reshape(-1, 3), contacts)
        return F_t @ r.axial_force + F_r @ r.contact_force[r.contacts].reshape(-1)

    grad = functional_gradient(robot, pos, res, F_t, F_r)
    x0 = pos.reshape(-1)
    h = 1e-6
    for j in rng.choice(x0.size, 6, replace=False):
        e = np.zeros_like(x0)
        e[j] = h
        fd = (g(x0 + e) - g(x0 - e)) / (2 * h)
        np.testing.assert_allclose(grad[:, j], fd, rtol=1e-4, atol=1e-6 * np.abs(grad).max())
    whole = r"^statics: no derivative where the supported framework is not infinitesimally rigid$"
    with pytest.raises(NotRigidError, match=whole):
        functional_gradient(robot, pos, solve_statics(robot, pos, [0], on_flexible="nan"), F_t)


@pytest.mark.parametrize("mu", [0.3, 1.0])
def test_carrying_optimum_against_cvxpy(mu: float) -> None:
    """The smallest load ratio over all equilibria in the friction cones, by cvxpy (a
    second formulation); the returned self-stress is an equilibrium inside the cones."""
    import cvxpy as cp

    robot, pos, contacts = wobbled("pyramid34", 20, amp=0.05)
    res = carriable(robot, pos, contacts, mu=mu, gravity=5.0)
    R = unit_rows(pos, robot.edges)
    n, m, c = robot.n_vertices, robot.n_edges, sorted(contacts)
    w = joint_loads(robot, 5.0).reshape(-1)
    t, r, rho = cp.Variable(m), cp.Variable((len(c), 3)), cp.Variable()
    S = np.zeros((3 * n, 3 * len(c)))
    for a, v in enumerate(c):
        S[3 * v : 3 * v + 3, 3 * a : 3 * a + 3] = np.eye(3)
    cons = [R.T @ t - S @ cp.reshape(r, (3 * len(c),), order="C") == w, t <= rho * 20.0, -t <= rho * 30.0]
    cons += [cp.norm(r[a, :2]) <= mu * r[a, 2] for a in range(len(c))]
    cp.Problem(cp.Minimize(rho), cons).solve()
    assert res.load_ratio == pytest.approx(float(rho.value), rel=1e-4, abs=1e-6)
    assert res.feasible == (res.load_ratio <= 1.0)
    assert res.status.endswith("Solved")
    tt, cf = res.axial_force, res.contact_force
    assert tt is not None and cf is not None
    np.testing.assert_allclose(R.T @ tt - cf.reshape(-1), w, atol=1e-5 * np.abs(w).max())
    assert np.all(cf[[v for v in range(n) if v not in c]] == 0.0)
    f = cf[c]
    assert np.all(np.linalg.norm(f[:, :2], axis=1) <= mu * f[:, 2] + 1e-6)
    assert np.all(tt <= res.load_ratio * 20.0 + 1e-6) and np.all(-tt <= res.load_ratio * 30.0 + 1e-6)


def test_carrying_without_limits_and_bad_mu() -> None:
    robot, pos, contacts = wobbled("pyramid34", 21)
    lim = robot.limits
    free = Robot("p", pos, robot.edges, ActuatorLimits(lim.min_length, lim.max_length, lim.diameter), robot.masses)
    res = carriable(free, pos, contacts)
    assert res.feasible and math.isnan(res.load_ratio) and res.axial_force is not None
    for mu in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(InputError, match="mu: must be a positive number"):
            carriable(robot, pos, contacts, mu=mu)


@pytest.mark.parametrize("N", [5, 40, 400])
def test_factor_pivots_and_smallest_eigenvalue(N: int) -> None:
    """``_Factor`` (dense up to DENSE_LIMIT, sparse LU above): solves match numpy, the
    smallest eigenvalue matches ``eigvalsh``, and the smallest pivot is the smallest
    ``L_ii^2`` of numpy's Cholesky factor (no pivoting: the same pivots), never below the
    smallest eigenvalue."""
    import scipy.sparse as sp

    rng = np.random.default_rng(N)
    B = sp.random(N, N, density=min(1.0, 8 / N), random_state=N) + sp.identity(N)
    K = (B.T @ B + 1e-3 * sp.identity(N)).tocsc()
    Kd = K.toarray()
    fac = eq._Factor(K)
    assert fac.dense == (N <= eq.DENSE_LIMIT)
    b = rng.normal(size=N)
    np.testing.assert_allclose(fac.solve(b), np.linalg.solve(Kd, b), rtol=1e-8, atol=1e-10)
    lam = np.linalg.eigvalsh(Kd)[0]
    assert fac.lambda_min() == pytest.approx(lam, rel=1e-3 if N > eq.DENSE_LIMIT else 1e-10)
    if fac.dense:
        pivots = np.diag(np.linalg.cholesky(Kd)) ** 2
        assert fac.pivot_min() == pytest.approx(pivots.min(), rel=1e-10)
    assert fac.pivot_min() >= lam * (1 - 1e-9)


def test_a_flexible_result_has_the_documented_shapes() -> None:
    robot, pos, _ = wobbled("octahedron", 7)
    res = solve_statics(robot, pos, [0], on_flexible="nan")
    n, m = robot.n_vertices, robot.n_edges
    assert res.contact_force.shape == (n, 3) and res.displacement.shape == (n, 3) and res.axial_force.shape == (m,)
    assert res.normals.shape == (1, 3) and res.contacts.tolist() == [0]
    np.testing.assert_allclose(res.normals, [[0.0, 0.0, 1.0]])
    assert res.rigid is False and res.limits is robot.limits
    assert res.weight == pytest.approx(-joint_loads(robot).sum(), rel=1e-12)


# --- Session 4: survivors of the full run with one rayon thread (out/s4/statics-before.txt) ---

BASE = np.array([[np.cos(a), np.sin(a), 0.0] for a in (0.0, 2 * np.pi / 3, 4 * np.pi / 3)])


def lever_tripod(fractions: list[float], m_base: float = 0.5, m_top: float = 3.0, h: float = 1.2) -> Robot:
    """A tetrahedron on its base triangle whose apex sits where the lever rule gives each
    contact the fraction ``fractions[j]`` of the weight as its normal force.

    For any support the vertical reactions balance the weight and its moments about the
    ground plane (horizontal reactions at z = 0 have none), so contact j carries
    ``m_base g + m_top g lambda_j`` with ``lambda`` the apex's barycentric coordinates.
    """
    W = 3 * m_base + m_top
    lam = (np.asarray(fractions) * W - m_base) / m_top
    apex = lam @ BASE + [0.0, 0.0, h]
    edges = np.array([[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]])
    lim = ActuatorLimits(0.1, 5.0, 0.01, max_compression=100.0, max_tension=50.0)
    return Robot("lever", np.vstack([BASE, apex]), edges, lim, np.array([m_base] * 3 + [m_top]))


def test_lever_rule_normal_forces() -> None:
    """The pinned normal forces are the lever rule's, including a slight pull."""
    for f in ([0.3, 0.3, 0.4], [0.6, 0.5, -0.1]):
        robot = lever_tripod(f)
        res = solve_statics(robot, robot.positions, [0, 1, 2], gravity=2.0)
        np.testing.assert_allclose(res.normal_force, np.array(f) * res.weight, atol=1e-12 * res.weight)


def test_unilateral_releases_the_pulling_contact_and_stops_when_it_tips() -> None:
    """Contact 2 pulls by 1e-5 of the weight (a light robot: W = 1.2e-3 N): it is
    released (the hardest pull, not the first contact), the rest tips, and nothing else
    is released after that; the message says it tips."""
    robot = lever_tripod([0.6, 0.40001, -1e-5])
    g = 2e-4  # W = 6 kg * 2e-4 m/s^2 = 1.2e-3 N
    pinned = solve_statics(robot, robot.positions, [0, 1, 2], gravity=g)
    assert pinned.normal_force[2] == pytest.approx(-1e-5 * pinned.weight, rel=1e-6)
    uni = solve_statics(robot, robot.positions, [0, 1, 2], gravity=g, contact_model="unilateral", on_flexible="nan")
    assert uni.lifted.tolist() == [2] and uni.contacts.tolist() == [0, 1] and not uni.rigid
    with pytest.raises(NotRigidError) as err:
        solve_statics(robot, robot.positions, [0, 1, 2], gravity=g, contact_model="unilateral")
    assert str(err.value).endswith(" (it tips: the contacts that would pull were released)")


def test_unilateral_keeps_a_contact_that_pushes_barely() -> None:
    """Contact 2 pushes with 1e-10 of the weight: nothing is released, and the result is
    the pinned one (sigma_min computed, as pinned)."""
    robot = lever_tripod([0.6, 0.4 - 1e-10, 1e-10])
    pinned = solve_statics(robot, robot.positions, [0, 1, 2])
    assert 0 < pinned.normal_force[2] < 1e-9 * pinned.weight
    uni = solve_statics(robot, robot.positions, [0, 1, 2], contact_model="unilateral")
    assert uni.lifted.size == 0 and uni.rigid and uni.contacts.tolist() == [0, 1, 2]
    assert uni.sigma_min == pytest.approx(pinned.sigma_min, rel=1e-12)
    np.testing.assert_allclose(uni.axial_force, pinned.axial_force, atol=1e-12 * pinned.weight)


def test_without_gravity_nothing_pulls_and_nothing_lifts() -> None:
    robot = lever_tripod([0.6, 0.5, -0.1])
    res = solve_statics(robot, robot.positions, [0, 1, 2], gravity=0.0, contact_model="unilateral")
    assert res.weight == 0.0 and res.lifted.size == 0 and res.rigid
    assert np.all(res.axial_force == 0.0) and np.all(res.contact_force == 0.0)


def test_a_pinned_flex_message_has_no_tipping_clause() -> None:
    robot, pos, _ = wobbled("octahedron", 6)
    with pytest.raises(NotRigidError) as err:
        solve_statics(robot, pos, [0])
    assert str(err.value).endswith("the elastic forces are not unique")


def test_exactly_eight_contacts_are_listed_without_an_ellipsis() -> None:
    big = get_robot("pyramid34")
    flat = big.positions.copy()
    flat[:, 1] += 0.37 * flat[:, 2]
    flat[:, 2] = 0.0  # a planar framework flexes out of its plane
    flat_robot = Robot("p", flat, big.edges, big.limits, big.masses)
    with pytest.raises(NotRigidError, match=r"contacts \[0, 1, 2, 3, 4, 5, 6, 7\] pinned is not"):
        solve_statics(flat_robot, flat, list(range(8)))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"gravity": math.inf}, r"^gravity: must be a finite number >= 0 m/s\^2, got inf$"),
        ({"contact_model": "sticky"}, r"^contact_model: expected 'pinned' or 'unilateral', got 'sticky'$"),
        ({"normals": np.ones((2, 3))}, r"^normals: expected a finite \(3, 3\) array, got shape \(2, 3\)$"),
        ({"contacts": [2, 3, 6]}, r"^contacts: vertex 6 does not exist \(there are 6 vertices\)$"),
    ],
)
def test_more_bad_input_is_named(kwargs: dict, message: str) -> None:
    robot = get_robot("octahedron")
    args = {"contacts": [0, 1, 2], **kwargs}
    with pytest.raises(InputError, match=message):
        solve_statics(robot, robot.positions, args.pop("contacts"), **args)


def test_small_gravity_is_accepted_and_scales_the_forces() -> None:
    robot, pos, contacts = wobbled("octahedron", 8)
    a = solve_statics(robot, pos, contacts, gravity=0.5)
    b = solve_statics(robot, pos, contacts, gravity=G)
    np.testing.assert_allclose(a.axial_force * (G / 0.5), b.axial_force, rtol=1e-10, atol=1e-12 * b.weight)


def test_float32_normals_give_float64_unit_normals() -> None:
    robot, pos, contacts = wobbled("pyramid34", 9)
    rng = np.random.default_rng(9)
    nrm = (np.tile([0.0, 0.0, 1.0], (len(contacts), 1)) + 0.3 * rng.normal(size=(len(contacts), 3))).astype(np.float32)
    res = solve_statics(robot, pos, contacts, normals=nrm)
    n64 = nrm.astype(np.float64)
    np.testing.assert_allclose(res.normals, n64 / np.linalg.norm(n64, axis=1, keepdims=True), rtol=0, atol=1e-15)


def test_friction_utilisation_at_zero_and_small_normal_forces() -> None:
    """``ft / (mu fn)`` for any ``fn > 0`` (0.5 N here), inf at ``fn = 0`` exactly."""
    robot, pos, contacts = wobbled("octahedron", 4)
    res = solve_statics(robot, pos, contacts)
    cf = np.zeros_like(res.contact_force)
    cf[res.contacts] = [0.0, 0.0, 5.0]
    cf[res.contacts[0]] = [0.1, 0.0, 0.5]
    assert replace(res, contact_force=cf).friction_utilisation(0.5) == pytest.approx(0.1 / (0.5 * 0.5), rel=1e-12)
    cf[res.contacts[0]] = [0.1, 0.0, 0.0]
    assert replace(res, contact_force=cf).friction_utilisation(0.5) == math.inf


def test_tangent_frames_are_orthonormal_for_every_normal() -> None:
    from larkit.statics.carrying import _tangents

    rng = np.random.default_rng(5)
    nrm = np.vstack([np.eye(3), [[1, 1, 0], [1, 0, 1], [0.9, 0.1, 0.0], [-1, 0, 0]], rng.normal(size=(20, 3))])
    nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    t1, t2 = _tangents(nrm)
    for a, b in ((t1, t1), (t2, t2)):
        np.testing.assert_allclose(np.einsum("ij,ij->i", a, b), 1.0, atol=1e-14)
    for a, b in ((t1, t2), (t1, nrm), (t2, nrm)):
        np.testing.assert_allclose(np.einsum("ij,ij->i", a, b), 0.0, atol=1e-14)


def cvxpy_ratio(robot: Robot, pos: np.ndarray, contacts: list[int], mu: float, gravity: float, nrm=None) -> float:
    """The carrying problem's optimum by cvxpy, cones built on the given unit normals."""
    import cvxpy as cp

    R = unit_rows(pos, robot.edges)
    n, m, c = robot.n_vertices, robot.n_edges, sorted(contacts)
    nrm = np.tile([0.0, 0.0, 1.0], (len(c), 1)) if nrm is None else nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    w = joint_loads(robot, gravity).reshape(-1)
    t, r, rho = cp.Variable(m), cp.Variable((len(c), 3)), cp.Variable()
    S = np.zeros((3 * n, 3 * len(c)))
    for a, v in enumerate(c):
        S[3 * v : 3 * v + 3, 3 * a : 3 * a + 3] = np.eye(3)
    cons = [R.T @ t - S @ cp.reshape(r, (3 * len(c),), order="C") == w]
    lim = robot.limits
    if lim.max_tension is not None:
        cons.append(t <= rho * lim.max_tension)
    if lim.max_compression is not None:
        cons.append(-t <= rho * lim.max_compression)
    for a in range(len(c)):
        fn = r[a] @ nrm[a]
        cons.append(cp.norm(r[a] - fn * nrm[a]) <= mu * fn)
    prob = cp.Problem(cp.Minimize(rho), cons)
    prob.solve()
    return float(rho.value) if prob.status == "optimal" else math.inf


@pytest.mark.parametrize("mu", [None, 0.7, 0.9])
def test_carrying_on_a_slope_needs_mu_above_its_tangent(mu: float | None) -> None:
    """Every contact on a slope of tan = 0.8 (normals given tilted, 2.5 long): the
    reactions sum to the weight, vertical, which fits in the friction cones exactly when
    mu >= 0.8. The default mu (0.5) and 0.7 fail; 0.9 carries it, at cvxpy's optimum."""
    robot, pos, contacts = wobbled("pyramid34", 20, amp=0.05)
    nrm = 2.5 * np.tile([0.8, 0.0, 1.0], (len(contacts), 1))
    kw = {} if mu is None else {"mu": mu}
    res = carriable(robot, pos, contacts, gravity=5.0, normals=nrm, **kw)
    assert res.feasible is (mu == 0.9)
    if mu == 0.9:
        assert res.load_ratio == pytest.approx(cvxpy_ratio(robot, pos, contacts, 0.9, 5.0, nrm), rel=1e-4)
        cf = res.contact_force
        assert cf is not None
        np.testing.assert_allclose(cf.sum(axis=0), [0.0, 0.0, -joint_loads(robot, 5.0).sum()], atol=1e-5)
    else:
        assert res.load_ratio == math.inf and "Infeasible" in res.status


def test_carrying_with_one_limit_only_against_cvxpy() -> None:
    robot, pos, contacts = wobbled("pyramid34", 23, amp=0.05)
    lim = robot.limits
    only_c = ActuatorLimits(lim.min_length, lim.max_length, lim.diameter, mass=0.4, max_compression=30.0)
    r2 = Robot("p", pos, robot.edges, only_c, robot.masses)
    res = carriable(r2, pos, contacts, mu=0.7)
    assert math.isfinite(res.load_ratio)
    assert res.load_ratio == pytest.approx(cvxpy_ratio(r2, pos, contacts, 0.7, G), rel=1e-4)


def test_carrying_feasibility_follows_the_ratio_under_scaled_limits() -> None:
    """The load ratio is homogeneous in the limits: dividing both by s multiplies it by s;
    feasible exactly when it is <= 1 (1.5: not; 0.8: yes)."""
    robot, pos, contacts = wobbled("pyramid34", 24, amp=0.05)
    base = carriable(robot, pos, contacts, mu=0.8)
    for target, ok in ((1.5, False), (0.8, True)):
        s = target / base.load_ratio
        lim = replace(robot.limits, max_compression=30.0 / s, max_tension=20.0 / s)
        res = carriable(Robot("p", pos, robot.edges, lim, robot.masses), pos, contacts, mu=0.8)
        assert res.load_ratio == pytest.approx(target, rel=1e-4) and res.feasible is ok


@pytest.mark.parametrize("limited", [True, False])
def test_carrying_infeasible_when_the_load_needs_a_pull(limited: bool) -> None:
    """Contact 2 would have to pull by 10 % of the weight (lever rule): no equilibrium in
    the friction cones, with or without force limits; the status says so."""
    robot = lever_tripod([0.6, 0.5, -0.1])
    if not limited:
        free = replace(robot.limits, max_compression=None, max_tension=None)
        robot = Robot("l", robot.positions, robot.edges, free, robot.masses)
    res = carriable(robot, robot.positions, [0, 1, 2], mu=0.8)
    assert res.feasible is False and res.axial_force is None and res.contact_force is None
    assert "Infeasible" in res.status
    assert (res.load_ratio == math.inf) if limited else math.isnan(res.load_ratio)


def test_carrying_prints_nothing(capfd: pytest.CaptureFixture[str]) -> None:
    robot, pos, contacts = wobbled("octahedron", 25)
    carriable(robot, pos, contacts)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_carrying_solver_failures_are_named(monkeypatch: pytest.MonkeyPatch) -> None:
    import clarabel

    robot, pos, contacts = wobbled("pyramid34", 26)
    real = clarabel.DefaultSettings

    def one_iteration():
        s = real()
        s.max_iter = 1
        return s

    monkeypatch.setattr(clarabel, "DefaultSettings", one_iteration)
    with pytest.raises(SolverError, match=r"^clarabel: MaxIterations on the carrying problem$"):
        carriable(robot, pos, contacts)
    monkeypatch.setattr(clarabel, "DefaultSettings", real)

    def refuses(*args, **kwargs):
        raise ValueError("bad data")

    monkeypatch.setattr(clarabel, "DefaultSolver", refuses)
    with pytest.raises(SolverError, match=r"^clarabel failed on the carrying problem: bad data$"):
        carriable(robot, pos, contacts)


def test_every_joint_held_carries_its_own_weight() -> None:
    """All joints pinned: nothing can move, so no actuator strains (t = 0) and each contact
    holds its own joint's load; rigid with sigma_min inf (NaN without sigma); the
    derivatives vanish (t stays 0 whatever the positions)."""
    from larkit.statics.sensitivity import statics_jacobians

    robot, pos, _ = wobbled("octahedron", 11)
    everyone = np.arange(robot.n_vertices)
    for want in (True, False):
        res = solve_statics(robot, pos, everyone, sigma=want)
        assert res.rigid and (res.sigma_min == math.inf if want else math.isnan(res.sigma_min))
        assert np.all(res.axial_force == 0.0) and np.all(res.displacement == 0.0)
        np.testing.assert_array_equal(res.contact_force, -joint_loads(robot))
        dt, dr = statics_jacobians(robot, pos, res)
        assert dt.shape == (robot.n_edges, 3 * robot.n_vertices) and not dt.any() and not dr.any()


def test_three_legs_alone_are_a_square_rigid_support() -> None:
    """Three legs meeting at an apex, no base actuators: 3 free coordinates, 3 rows, rigid;
    the legs' forces are the apex's 3 x 3 equilibrium solve."""
    pos = np.vstack([BASE, [0.2, -0.1, 1.1]])
    lim = ActuatorLimits(0.1, 5.0, 0.01)
    robot = Robot("legs", pos, np.array([[0, 3], [1, 3], [2, 3]]), lim, np.array([1.0, 1.0, 1.0, 2.0]))
    res = solve_statics(robot, pos, [0, 1, 2])
    assert res.rigid
    dirs = (pos[3] - pos[:3]) / np.linalg.norm(pos[3] - pos[:3], axis=1)[:, None]
    t = np.linalg.solve(dirs.T, np.array([0.0, 0.0, -2.0 * G]))  # sum_k t_k d_k = w at the apex
    np.testing.assert_allclose(res.axial_force, t, rtol=1e-10)


def tilted_near_flat(eps: float) -> tuple[Robot, np.ndarray, list[int], float, float]:
    """pyramid34 squashed flat, bumped out of its plane by ``eps`` (m, per joint) and
    tilted; pinned at 9 joints. Returns the robot, positions, contacts, the smallest
    singular value of R_f by a dense SVD, and the documented rank tolerance
    ``rank_rtol * max(shape) * sqrt(||R_f||_1 ||R_f||_inf)`` (a bound on ||R_f||_2)."""
    from scipy.spatial.transform import Rotation

    from larkit.tolerances import TOL

    big = get_robot("pyramid34")
    flat = big.positions.copy()
    flat[:, 1] += 0.37 * flat[:, 2]
    flat[:, 2] = 0.0
    bump = np.random.default_rng(0).normal(size=len(flat))
    Q = Rotation.from_rotvec([0.3, -0.5, 0.2]).as_matrix()
    pos = (flat + eps * bump[:, None] * [0.0, 0.0, 1.0]) @ Q.T
    contacts = list(range(9))
    held = np.zeros(3 * len(pos), dtype=bool)
    held[: 3 * 9] = True
    Rf = unit_rows(pos, big.edges)[:, ~held]
    a = np.abs(Rf)
    tol = TOL.rank_rtol * max(Rf.shape) * math.sqrt(a.sum(axis=0).max() * a.sum(axis=1).max())
    return Robot("p", pos, big.edges, big.limits, big.masses), pos, contacts, float(np.linalg.svd(Rf)[1].min()), tol


@pytest.mark.parametrize("ratio", [0.8, 3.0])
def test_rigidity_is_decided_at_the_rank_tolerance(ratio: float) -> None:
    """A near-flat framework whose smallest singular value (dense SVD, linear in the bump:
    calibrated here) is 0.8 or 3 times the rank tolerance: flexible below, rigid above,
    and then sigma_min is the SVD's."""
    _, _, _, s1, tol = tilted_near_flat(1e-5)
    robot, pos, contacts, s, tol = tilted_near_flat(1e-5 * ratio * tol / s1)
    assert s / tol == pytest.approx(ratio, rel=0.02)
    res = solve_statics(robot, pos, contacts, on_flexible="nan")
    assert res.rigid is (ratio > 1)
    if res.rigid:
        assert res.sigma_min == pytest.approx(s, rel=1e-3)


@pytest.mark.parametrize("eps", [1e-6, 1e-5])
def test_without_sigma_a_vanishing_pivot_means_flexible(eps: float) -> None:
    """The no-sigma path: flexible exactly when the smallest Cholesky pivot of K_ff / k
    (numpy's, no pivoting, as the dense factor) is below the squared rank tolerance."""
    robot, pos, contacts, _, tol = tilted_near_flat(eps)
    held = np.zeros(3 * len(pos), dtype=bool)
    held[: 3 * 9] = True
    Rf = unit_rows(pos, robot.edges)[:, ~held]
    pivot = float(np.min(np.diag(np.linalg.cholesky(Rf.T @ Rf)) ** 2))
    res = solve_statics(robot, pos, contacts, on_flexible="nan", sigma=False)
    assert res.rigid is (pivot > tol**2)
    assert (pivot > tol**2) is (eps == 1e-5)  # both sides are tested


def test_factor_boundary_accuracy_and_reproducibility() -> None:
    """``_Factor`` is dense up to DENSE_LIMIT inclusive; the sparse smallest eigenvalue of
    a random spectrum is accurate to 1e-6 (eigvalsh of the diagonal: its minimum) and the
    same, bit for bit, when computed again."""
    import scipy.sparse as sp

    assert eq._Factor(sp.identity(eq.DENSE_LIMIT, format="csc")).dense
    d = 1.0 + np.random.default_rng(0).random(400)
    fac = eq._Factor(sp.diags(d, format="csc"))
    assert not fac.dense
    lam = fac.lambda_min()
    assert lam == pytest.approx(d.min(), rel=1e-6)
    assert fac.lambda_min() == lam


def test_float32_or_integer_positions_give_the_float64_forces() -> None:
    robot, pos, contacts = wobbled("octahedron", 12)
    ref = solve_statics(robot, pos.astype(np.float32).astype(np.float64), contacts)
    res = solve_statics(robot, pos.astype(np.float32), contacts)
    np.testing.assert_allclose(res.axial_force, ref.axial_force, rtol=1e-12, atol=1e-12 * ref.weight)
    grid = get_robot("octahedron")
    ints = np.rint(grid.positions * 4).astype(np.int64)
    a = solve_statics(grid, ints, [0, 1, 2])
    b = solve_statics(grid, ints.astype(np.float64), [0, 1, 2])
    np.testing.assert_array_equal(a.axial_force, b.axial_force)
