"""Rolling is a rigid motion that ends supported; landing angles against independent methods."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from larkit.kinematics import centre_of_mass
from larkit.locomotion.contacts import contact_vertices, height_above_ground, support_polygon
from larkit.locomotion.rolling import (
    Pivot,
    RollError,
    choose_pivot,
    landing_angle_numeric,
    landing_angles_plane,
    roll_until_supported,
    rotate_about_axis,
    settle,
)
from larkit.robots import get_robot
from larkit.terrain import FlatGround, Slope, Step
from larkit.tolerances import TOL

TERRAINS = {
    "flat": None,
    "flat-raised": FlatGround(0.3),
    "slope": Slope.from_angle(np.deg2rad(8.0), (0.6, 0.8)),
    "step": Step(height_m=0.25, position=1.0, ramp=0.4),
}


def _leaning_cloud(rng: np.random.Generator, terrain) -> tuple[np.ndarray, np.ndarray]:
    """A random rigid point cloud standing on the terrain, its top sheared far enough to tip."""
    n = int(rng.integers(5, 14))
    p = rng.uniform(-1, 1, size=(n, 3)) * [1.0, 1.0, 0.8]
    p[:, 2] += 0.9
    p[:, :2] += p[:, 2:3] * rng.uniform(-1.5, 1.5, size=2)  # shear: the CoM leans over
    masses = rng.uniform(0.5, 2.0, size=n)
    # Lowered onto the terrain until its lowest vertex touches: one contact, not supported,
    # so every cloud must roll (settling it first would leave nothing to test).
    p[:, 2] -= float(np.min(height_above_ground(p, terrain)))
    return p, masses


def test_rotate_about_axis_is_rigid_and_fixes_the_axis():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(30, 3))
    a, u = rng.normal(size=3), rng.normal(size=3)
    u /= np.linalg.norm(u)
    q = rotate_about_axis(p, a, u, 0.7)
    assert np.allclose(pdist(q), pdist(p), rtol=0, atol=1e-13)
    on_axis = a + np.outer([0.0, 1.5, -2.0], u)
    assert np.allclose(rotate_about_axis(on_axis, a, u, 0.7), on_axis, atol=1e-15)
    # Against the rotation matrix from scipy.
    from scipy.spatial.transform import Rotation

    assert np.allclose(q, a + Rotation.from_rotvec(0.7 * u).apply(p - a), atol=1e-13)


@pytest.mark.parametrize("seed", range(20))
def test_closed_form_landing_angle_matches_bisection(seed):
    rng = np.random.default_rng(100 + seed)
    compared = 0
    for name in ("flat", "slope"):
        terrain = TERRAINS[name]
        pos, masses = _leaning_cloud(rng, terrain)
        polygon = support_polygon(pos, contact_vertices(pos, terrain))
        com = centre_of_mass(pos, masses)
        if polygon.contains(com[:2]):
            continue
        pivot = choose_pivot(pos, com, polygon)
        normal = np.array([0.0, 0.0, 1.0]) if terrain is None else np.array([*(-np.array(terrain.gradient_xy)), 1.0])
        angles = landing_angles_plane(pos, pivot, normal, 0.0)
        numeric, who = landing_angle_numeric(pos, pivot, terrain)
        assert np.min(angles) == pytest.approx(numeric, abs=1e-10)
        assert who == int(np.argmin(angles))
        compared += 1
    assert compared == 2  # both terrains compared: a cloud on one contact is never supported


@pytest.mark.parametrize("terrain_name", sorted(TERRAINS))
@pytest.mark.parametrize("seed", range(12))
def test_roll_is_rigid_lands_on_ground_and_ends_supported(terrain_name, seed):
    terrain = TERRAINS[terrain_name]
    rng = np.random.default_rng(seed)
    pos, masses = _leaning_cloud(rng, terrain)
    res = roll_until_supported(pos, masses, terrain)
    q = res.positions
    assert np.max(np.abs(pdist(q) - pdist(pos))) <= 1e-12 * max(1.0, pdist(pos).max())
    h = height_above_ground(q, terrain)
    assert h.min() >= -1e-12  # no vertex below the ground
    assert np.all(np.abs(h[res.contacts]) <= TOL.contact_atol)
    assert np.array_equal(res.contacts, contact_vertices(q, terrain))
    poly = support_polygon(q, res.contacts)
    assert poly.contains(centre_of_mass(q, masses)[:2])
    assert all(0 < a <= np.pi for a in res.angles)
    # It had to roll, and each roll lowers the centre of mass (gravity does the work).
    assert res.rolled
    assert centre_of_mass(q, masses)[2] < centre_of_mass(pos, masses)[2]


def _tetrahedron_leaning() -> np.ndarray:
    # Base triangle on the ground, apex far beyond the edge 0-1 (y < 0).
    return np.array([[0.0, 0, 0], [1.0, 0, 0], [0.5, 0.8, 0], [0.5, -0.9, 0.6]])


def test_leaning_tetrahedron_rolls_onto_its_face_by_the_dihedral_angle():
    p = _tetrahedron_leaning()
    res = roll_until_supported(p, np.ones(4))
    assert res.n_rolls == 1 and set(res.pivots[0].vertices) == {0, 1}
    # Expected angle: the one taking face (0, 1, 3)'s outward normal to -z.
    n = np.cross(p[1] - p[0], p[3] - p[0])
    n /= np.linalg.norm(n)
    if n @ (p[2] - p[0]) > 0:
        n = -n
    assert res.angles[0] == pytest.approx(np.arccos(-n[2]), abs=1e-12)
    assert sorted(res.contacts.tolist()) == [0, 1, 3]


def test_single_contact_rolls_until_supported():
    # A tetrahedron balanced on its apex with the CoM off to one side.
    p = _tetrahedron_leaning()
    p[:, 2] = 0.6 - p[:, 2]  # flip upside down: vertex 3 on the ground
    p[:, 0] += 0.3 * p[:, 2]
    res = roll_until_supported(p, np.ones(4))
    assert res.n_rolls >= 2 and len(res.pivots[0].vertices) == 1
    assert len(res.contacts) == 3
    assert abs(res.pivots[0].axis[2]) < 1e-15  # horizontal axis through the single contact


def test_two_contacts_beyond_the_end_pivot_about_the_end():
    # A rod-like body on two contacts along x, CoM beyond the x = 1 end.
    p = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.6, 0.0, 0.5], [1.6, 0.3, 0.5], [1.6, -0.3, 0.5]])
    polygon = support_polygon(p, contact_vertices(p))
    pivot = choose_pivot(p, centre_of_mass(p, np.ones(5)), polygon)
    assert pivot.vertices == (1,)
    res = roll_until_supported(p, np.ones(5))
    assert support_polygon(res.positions, res.contacts).contains(centre_of_mass(res.positions, np.ones(5))[:2])


def test_several_vertices_land_at_once():
    # A unit cube standing on an edge, its faces at 44 and 46 degrees to the ground: the
    # CoM leans over the 44 degree side and a 44 degree roll brings two vertices down together.
    cube = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    tilt = np.deg2rad(45.0 - 1.0)
    p = rotate_about_axis(cube, np.zeros(3), np.array([1.0, 0, 0]), -tilt)
    p[:, 2] -= p[:, 2].min()
    assert len(contact_vertices(p)) == 2
    res = roll_until_supported(p, np.ones(8))
    assert res.n_rolls == 1 and res.angles[0] == pytest.approx(np.deg2rad(45.0 - 1.0), abs=1e-12)
    assert len(res.contacts) == 4


def test_com_exactly_on_an_edge_does_not_roll():
    # Unit square base, four top vertices leaning back to x = -0.5: the CoM is at x = 0,
    # exactly above the base edge x = 0.
    base = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    top = [[-0.5, 0, 1], [-0.5, 1, 1], [-0.5, 0.25, 1], [-0.5, 0.75, 1]]
    p = np.array(base + top, dtype=float)
    masses = np.ones(8)
    assert centre_of_mass(p, masses)[0] == 0.0
    res = roll_until_supported(p, masses)
    assert not res.rolled and np.array_equal(res.positions, p)


def test_pyramid34_tipped_rolls_rigidly():
    robot = get_robot("pyramid34")
    p = robot.positions.copy()
    p[:, 0] += 2.5 * p[:, 2]  # shear the top beyond the base edge (not a rigid motion; fine)
    res = roll_until_supported(p, robot.masses)
    assert res.rolled
    assert np.max(np.abs(pdist(res.positions) - pdist(p))) < 1e-12
    assert height_above_ground(res.positions).min() >= -1e-12


def test_settle_on_a_slope_puts_the_robot_on_a_face():
    robot = get_robot("octahedron")
    slope = Slope.from_angle(np.deg2rad(10.0))
    res = settle(robot.positions, robot.masses, slope)
    assert len(res.contacts) >= 3
    assert height_above_ground(res.positions, slope).min() >= -1e-12
    assert support_polygon(res.positions, res.contacts).contains(centre_of_mass(res.positions, robot.masses)[:2])


def test_errors():
    p = np.array([[0.0, 0, 1.0], [1.0, 0, 1.0], [0, 1, 1.0]])
    with pytest.raises(RollError, match="no vertex is on the ground"):
        roll_until_supported(p, np.ones(3))
    # A flat body lying on the ground with all vertices on the axis: nothing lands.
    line = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])
    pivot = Pivot(np.zeros(3), np.array([1.0, 0, 0]), (0, 1))
    assert np.all(np.isinf(landing_angles_plane(line, pivot)))
