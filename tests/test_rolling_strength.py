"""Rolling against independent computations (issue 22: mutants in locomotion/rolling.py).

Landing angles are checked against a brute-force scan of the rigid rotation
(``rotate_about_axis``, many more samples than the code's own scan) or closed-form
geometry; the roll loop's contract (frames, limits, tolerances, messages) on hand-made
bodies whose outcome is known by construction.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import larkit.locomotion.rolling as rolling
from larkit.kinematics import centre_of_mass
from larkit.locomotion.contacts import height_above_ground, support_polygon
from larkit.locomotion.rolling import (
    Pivot,
    RollError,
    landing_angle_numeric,
    landing_angles_plane,
    roll_until_supported,
    rotate_about_axis,
    settle,
)
from larkit.terrain import FlatGround, Heightmap, Slope, Step

FINE = np.linspace(0.0, 2 * np.pi, 100_001)


def rotated(p: np.ndarray, pivot: Pivot, theta: np.ndarray) -> np.ndarray:
    """``p`` ``(3,)`` rotated by each angle about the pivot, by scipy's rotation vectors (not Rodrigues here)."""
    rot = Rotation.from_rotvec(theta[:, None] * pivot.axis[None])
    return pivot.point + rot.apply(p - pivot.point)


def first_downward_crossing(p: np.ndarray, pivot: Pivot, normal: np.ndarray, offset: float) -> float:
    """Brute force: the first sampled angle at which ``normal . p(theta) - offset`` drops to <= 0."""
    s = rotated(p, pivot, FINE) @ normal - offset
    j = np.flatnonzero((s[1:] <= 0) & (s[:-1] > 0))
    return float(FINE[j[0] + 1]) if j.size else np.inf


def random_pivot(rng: np.random.Generator, normal: np.ndarray, offset: float) -> Pivot:
    axis = rng.normal(size=3)
    axis -= 0.7 * (axis @ normal) * normal / (normal @ normal)  # mostly along the plane, not exactly
    axis /= np.linalg.norm(axis)
    point = rng.uniform(-1, 1, 3)
    point += (offset - normal @ point) / (normal @ normal) * normal  # on the plane
    return Pivot(point, axis, (0,))


@pytest.mark.parametrize(
    ("normal", "offset", "seed"),
    [
        (None, 0.0, 0),
        (None, 0.3, 1),
        ((0.0, 0.0, 1.0), -0.2, 2),
        ((-0.2, 0.1, 1.0), 0.1, 3),
        ((0.3, -0.1, 1.0), 0.0, 4),
    ],
)
def test_every_plane_landing_is_the_first_downward_crossing(normal, offset: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    nv = np.array([0.0, 0.0, 1.0]) if normal is None else np.asarray(normal, dtype=float)
    pivot = random_pivot(rng, nv, offset)
    p = pivot.point + rng.uniform(-1, 1, size=(6, 3))
    s0 = p @ nv - offset
    p += np.maximum(0.05 - s0, 0.0)[:, None] * nv / (nv @ nv)  # vertices 0-3 above the plane
    p[4:] -= (p[4:] @ nv - offset + [0.02, 0.3])[:, None] * nv / (nv @ nv)  # 4, 5 below (a contact's round-off, deeper)
    got = landing_angles_plane(p, pivot) if normal is None and offset == 0.0 else None
    got = landing_angles_plane(p, pivot, None if normal is None else nv, offset) if got is None else got
    assert np.all((got > 0) & (got < 2 * np.pi) | np.isinf(got))
    for i in range(len(p)):
        want = first_downward_crossing(p[i], pivot, nv, offset)
        if np.isinf(want):
            assert np.isinf(got[i]) or got[i] > 2 * np.pi - 1e-4  # never reaches (or grazes at the end)
        else:
            assert want - 7e-5 <= got[i] <= want  # within one sample before the first one at or below


def test_vertical_axis_never_lands() -> None:
    """About a vertical axis a vertex keeps its height: no landing (inf), closed form and scan."""
    pivot = Pivot(np.zeros(3), np.array([0.0, 0.0, 1.0]), (0,))
    p = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.5, 0.3]])
    assert np.all(np.isinf(landing_angles_plane(p, pivot)))
    step = Step(height_m=0.4, position=5.0, ramp=0.1)  # the vertices are on its lower, flat part
    assert landing_angle_numeric(p, pivot, step) == (np.inf, -1)


def test_numeric_landing_of_a_contact_that_rises_and_comes_down_on_a_step() -> None:
    """Vertex 1 starts on the ground, swings over the axis and lands on the upper level
    (z = 0.5) of a step at theta = 5 pi / 6: sin(theta) = 0.5 at y = -cos(theta) > 0."""
    step = Step(height_m=0.5, position=0.5, direction=(0.0, 1.0), ramp=0.01)
    pivot = Pivot(np.zeros(3), np.array([-1.0, 0.0, 0.0]), (0,))
    p = np.array([[0.0, 0.0, 0.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])  # 0 and 2 on the axis
    angle, who = landing_angle_numeric(p, pivot, step)
    assert who == 1
    assert angle == pytest.approx(5 * np.pi / 6, abs=1e-13)
    # the same when the landing falls in the last interval of a coarse scan
    angle, who = landing_angle_numeric(p, pivot, step, max_angle=5 * np.pi / 6 + 1e-4, scan=5)
    assert who == 1 and angle == pytest.approx(5 * np.pi / 6, abs=1e-13)
    # and nothing lands before it
    angle, who = landing_angle_numeric(p, pivot, step, max_angle=5 * np.pi / 6 - 1e-4)
    assert (angle, who) == (np.inf, -1)


def test_numeric_landing_catches_a_thin_wall() -> None:
    """A wall 1 cm wide and 0.9 m tall on the path: the first crossing is at the wall, as a
    brute-force scan of 200,001 angles finds, not on the floor behind it."""
    res = 0.005
    ys = np.arange(-0.1, 1.2 + res / 2, res)
    z = np.zeros((ys.size, 5))
    z[200, :] = 0.9  # the row at y = -0.1 + 200 * 0.005 = 0.9
    hm = Heightmap(z, res, origin=(-0.01, -0.1))
    pivot = Pivot(np.zeros(3), np.array([-1.0, 0.0, 0.0]), (0,))
    p = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    angle, who = landing_angle_numeric(p, pivot, hm)
    theta = np.linspace(0.0, np.pi, 200_001)
    path = np.stack([np.zeros_like(theta), np.sin(theta), np.cos(theta)], axis=1)  # vertex 1 at theta
    h = height_above_ground(path, hm)
    first = theta[int(np.argmax(h <= 0))]
    assert who == 1
    assert angle == pytest.approx(first, abs=2e-5)
    assert np.sin(angle) < 0.905  # at the wall, not on the floor beyond it (y ~ 1)


def test_landing_on_planes_is_closed_form(monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(*args, **kwargs):
        raise AssertionError("the numeric search ran on a plane")

    monkeypatch.setattr(rolling, "landing_angle_numeric", fail)
    p = leaning()
    for terrain in (None, FlatGround(0.0), Slope((0.0, 0.0), 0.0)):
        res = roll_until_supported(p, np.ones(4), terrain)
        assert res.n_rolls == 1


def leaning() -> np.ndarray:
    """A tetrahedron on its base, apex beyond the edge 0-1: exactly one roll, onto face (0, 1, 3)."""
    return np.array([[0.0, 0, 0], [1.0, 0, 0], [0.5, 0.8, 0], [0.5, -0.9, 0.6]])


def test_roll_frames_and_the_roll_limit() -> None:
    p = leaning()
    res = roll_until_supported(p, np.ones(4), max_rolls=1)
    assert res.n_rolls == 1 and len(res.frames) == 1
    assert np.array_equal(res.frames[-1], res.positions)
    np.testing.assert_allclose(
        res.frames[0], rotate_about_axis(p, res.pivots[0].point, res.pivots[0].axis, res.angles[0]), atol=1e-15
    )
    with pytest.raises(RollError, match=r"^roll: the centre of mass is still unsupported after 0 rolls$"):
        roll_until_supported(p, np.ones(4), max_rolls=0)
    none = roll_until_supported(res.positions, np.ones(4))
    assert none.frames == () and not none.rolled


def test_roll_with_several_rolls_records_every_frame() -> None:
    p = leaning()
    p[:, 2] = 0.6 - p[:, 2]  # on its apex, leaning
    p[:, 0] += 0.3 * p[:, 2]
    res = roll_until_supported(p, np.ones(4))
    assert res.n_rolls >= 2 and len(res.frames) == res.n_rolls
    q = p
    for frame, pivot, angle in zip(res.frames, res.pivots, res.angles, strict=True):
        q = rotate_about_axis(q, pivot.point, pivot.axis, angle)
        np.testing.assert_allclose(frame, q, atol=1e-12)


def test_contact_tolerance_is_the_given_one() -> None:
    """With atol = 1 cm, a vertex 5 mm up is a contact: the base triangle supports the CoM."""
    p = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.5, 0.9, 0.005], [0.5, 0.3, 0.8]])
    m = np.array([1.0, 1.0, 1.0, 1.0])
    assert support_polygon(p, np.array([0, 1])).signed_distance(centre_of_mass(p, m)[:2]) < -0.2
    res = roll_until_supported(p, m, atol=0.01)
    assert not res.rolled and sorted(res.contacts.tolist()) == [0, 1, 2]
    assert roll_until_supported(p, m).rolled  # with the default 1e-6 m it rolls
    s = settle(p + np.array([0.0, 0.0, 0.3]), m, atol=0.01)
    assert not s.rolled and sorted(s.contacts.tolist()) == [0, 1, 2]
    # the CoM 3 mm outside the polygon is supported within an atol of 5 mm, not within 1 mm
    q = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.5, 1.0, 0], [0.5, -0.003, 0.01]])
    mq = np.array([0.0, 0.0, 0.0, 1.0])
    assert not roll_until_supported(q, mq, atol=5e-3).rolled
    assert roll_until_supported(q, mq, atol=1e-3).rolled


def test_integer_positions() -> None:
    p = np.array([[0, 0, 2], [2, 0, 2], [0, 2, 2], [1, 1, 3]])  # ints, 2 m up
    res = settle(p, np.ones(4))
    assert res.positions.dtype == np.float64
    assert sorted(res.contacts.tolist()) == [0, 1, 2] and not res.rolled
    np.testing.assert_array_equal(res.positions, p - [0, 0, 2])
    on = roll_until_supported(p - [0, 0, 2], np.ones(4))
    assert on.positions.dtype == np.float64


def test_roll_errors_say_what(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(RollError, match=r"^roll: no vertex is on the ground$"):
        roll_until_supported(np.array([[0.0, 0, 1.0], [1.0, 0, 1.0], [0, 1, 1.0]]), np.ones(3))
    # a landing beyond half a turn (or none) is refused, not carried out
    for angle in (np.pi + 0.5, np.inf):
        monkeypatch.setattr(rolling, "_landing", lambda *a, angle=angle: (angle, 0))
        with pytest.raises(RollError, match=r"^roll about vertices \(0, 1\): no vertex lands within half a turn$"):
            roll_until_supported(leaning(), np.ones(4))


# ---- choose_pivot and the support polygon ---------------------------------------------------


def test_pivot_at_a_shared_corner_is_the_edge_the_com_is_farther_beyond() -> None:
    """Unit square, CoM beyond corner (1, 1): both edges through it are nearest; the pivot is
    the one whose line the CoM is farther beyond (checked for both orders of the edges)."""
    sq = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1, 0], [0.0, 1, 0], [0.5, 0.5, 1.0]])
    poly = support_polygon(sq, np.array([0, 1, 2, 3]))
    for com, want in (((1.3, 1.1, 0.5), {1, 2}), ((1.1, 1.3, 0.5), {2, 3})):
        pivot = rolling.choose_pivot(sq, np.array(com), poly)
        assert set(pivot.vertices) == want
        # a positive rotation lowers the CoM: its velocity axis x (com - point) points down
        assert np.cross(pivot.axis, np.array(com) - pivot.point)[2] < 0


def test_segment_support_pivots_about_the_end_beyond_which_the_com_lies() -> None:
    p = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.5, 0.0, 0.5]])
    poly = support_polygon(p, np.array([0, 1]))
    assert rolling.choose_pivot(p, np.array([-0.4, 0.1, 0.5]), poly).vertices == (0,)
    assert rolling.choose_pivot(p, np.array([1.4, 0.1, 0.5]), poly).vertices == (1,)
    assert set(rolling.choose_pivot(p, np.array([0.5, 0.3, 0.5]), poly).vertices) == {0, 1}


def test_single_contact_pivot_at_unit_offset_and_above_the_contact() -> None:
    p = np.array([[0.0, 0, 0], [1.0, 0, 1.0]])
    poly = support_polygon(p, np.array([0]))
    pivot = rolling.choose_pivot(p, np.array([1.0, 0.0, 1.0]), poly)  # horizontal offset exactly 1 m
    assert pivot.vertices == (0,)
    np.testing.assert_allclose(pivot.axis, [0.0, 1.0, 0.0], atol=0)  # z x (1, 0, 0)
    with pytest.raises(RollError, match=r"^choose_pivot: the centre of mass is above contact vertex 0: no direction"):
        rolling.choose_pivot(p, np.array([0.0, 0.0, 1.0]), poly)


def test_support_polygon_edges_and_distances_of_degenerate_hulls() -> None:
    pts = np.array([[0.0, 0, 0], [2.0, 0, 0], [1.0, 1, 0]])
    point = support_polygon(pts, np.array([0]))
    e = point.edges()
    assert e.shape == (0, 2) and e.dtype == np.int64
    seg = support_polygon(pts, np.array([0, 1]))
    assert seg.edges().tolist() == [[0, 1]]
    for xy in ((0.5, -0.3), (0.5, 0.3)):  # either side of a segment: outward is the distance (>= 0)
        dist, t, outward = seg.edge_distances(np.array(xy))
        assert outward[0] == pytest.approx(0.3) and dist[0] == pytest.approx(0.3) and t[0] == pytest.approx(0.25)
    tri = support_polygon(pts, np.array([0, 1, 2]))
    assert tri.contains(np.array([1.0, 0.0]), atol=0.0)  # on an edge counts, with no tolerance
    assert tri.contains(np.array([0.0, 0.0]), atol=0.0)  # a corner too
    assert not tri.contains(np.array([1.0, -1e-9]), atol=0.0)


def corners(points2: np.ndarray) -> list[int]:
    pos = np.concatenate([points2, np.zeros((len(points2), 1))], axis=1)
    return sorted(support_polygon(pos, np.arange(len(points2))).vertices.tolist())


def test_hull_corners_are_invariant_under_translation_and_scaling() -> None:
    """The collinearity test is relative (a cross product against tol * span^2): moving or
    scaling the contacts never changes which of them are corners."""
    thin = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1e-10]])  # a real, thin triangle
    flat = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1e-14]])  # collinear within round-off
    assert corners(thin) == [0, 1, 2] and corners(flat) == [0, 1]
    for pts in (thin, flat):
        want = corners(pts)
        for shift in ((100.0, 0.0), (0.0, -40.0), (3.0, 7.0)):
            assert corners(pts + np.array(shift)) == want
        for scale in (1e3, 1e-3):
            assert corners(pts * scale) == want


def test_support_polygon_keeps_its_contacts_and_says_what_is_missing() -> None:
    p = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.5, 0.5, 0], [0.5, 1.0, 0], [0.5, 0.5, 1.0]])
    contacts = np.array([0, 1, 2, 3])
    poly = support_polygon(p, contacts)
    np.testing.assert_array_equal(poly.contacts, contacts)  # every contact, interior ones too
    assert sorted(poly.vertices.tolist()) == [0, 1, 3]
    with pytest.raises(ValueError, match=r"^support_polygon: no vertex is in contact with the ground$"):
        support_polygon(p, np.zeros(0, dtype=np.int64))
