"""The independent checker's strength, part 3 (issue 22: the survivors of the full ``checker`` run).

Every expected value is derived by hand from a constructed case (stated in each test), by
brute force with the constraint layer's segment distance, or by dense sampling of the
motion; none is copied from the checker's output.
"""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import larkit.check as check_mod
import larkit.check_between as between_mod
from larkit.check import check_trajectory
from larkit.check_between import lipschitz_minimum, straight_line_rates
from larkit.check_common import ClassResult, segment_pair_distance
from larkit.constraints import segment_distance
from larkit.trajectory import Trajectory
from test_check_strength import traj as strength_traj


def traj(frames, edges, **kw) -> Trajectory:
    """test_check_strength's trajectory, with actuators from 1 cm to 9 m."""
    return strength_traj(frames, edges, **{"min_length": 0.01, "max_length": 9.0, **kw})


def _brute_min_distance(P: np.ndarray, edges: np.ndarray) -> tuple[float, tuple[int, int]]:
    """Smallest distance over every disjoint actuator pair of one frame (constraint layer)."""
    best, pair = math.inf, (-1, -1)
    for i in range(len(edges)):
        for j in range(i + 1, len(edges)):
            if set(edges[i].tolist()) & set(edges[j].tolist()):
                continue
            e1, e2 = edges[i], edges[j]
            d = float(segment_distance(P[[e1[0]]], P[[e1[1]]], P[[e2[0]]], P[[e2[1]]]).distance[0])
            if d < best:
                best, pair = d, (i, j)
    return best, pair


# --- frame classes (check.py) ---------------------------------------------------------------------


def test_a_class_with_nothing_to_check_is_reported_whole() -> None:
    """Two actuators sharing no joint have no joint angle: the angle class is there, empty,
    every field as documented (worst inf, frame 0, no members, ok, no violation, in rad),
    and the table and dict show it."""
    f = [[0, 0, 0.5], [1, 0, 0.5], [0, 2, 0.5], [1, 2, 0.5]]
    rep = check_trajectory(traj([f, f], [[0, 1], [2, 3]], min_angle=0.3), between=False)
    assert rep["angle"] == ClassResult("angle", math.inf, 0, (), "nothing to check", True, 0, "rad")
    row = next(c for c in rep.to_dict()["constraints"] if c["name"] == "angle")
    assert row == {
        "name": "angle",
        "ok": True,
        "worst": None,
        "unit": "rad",
        "frame": 0,
        "members": [],
        "where": "nothing to check",
        "n_violations": 0,
    }
    assert "  angle                       inf rad     0  ok        nothing to check" in rep.format_table().splitlines()


@pytest.mark.parametrize("collapsed", [1, 2])
def test_a_joint_angle_with_a_zero_length_actuator_is_zero(collapsed: int) -> None:
    """Joint 0 carries actuators 0 (0-1) and 1 (0-2). In frame 1 joint ``collapsed`` sits on
    joint 0: that actuator has no direction, and the angle is defined as 0 (a violation of
    any min_angle > 0, never NaN, never a passing value), the first or the second actuator."""
    f0 = [[0, 0, 0.5], [1, 0, 0.5], [0, 1, 0.5]]  # a right angle
    f1 = [list(p) for p in f0]
    f1[collapsed] = [0, 0, 0.5]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rep = check_trajectory(traj([f0, f1], [[0, 1], [0, 2]], min_length=0.0, min_angle=0.3), between=False)
    r = rep["angle"]
    assert (r.worst, r.frame, r.members, r.ok, r.n_violations) == (-0.3, 1, (0, 0, 1), False, 1)


def test_a_joint_angle_with_an_actuator_too_short_to_square_is_zero_without_a_warning() -> None:
    """Actuator 0 (0-1) is 1.4e-170 m long: its squared length underflows, so its norm is 0
    although its dot product with actuator 1 (1e-170) is not: the angle is 0 (as for a
    zero length, a violation) and no division by zero is reported."""
    f0 = [[0, 0, 0.5], [1, 0, 0.5], [0, 1, 0.5]]
    f1 = [[0, 0, 0.5], [1e-170, 1e-170, 0.5], [0, 1, 0.5]]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rep = check_trajectory(traj([f0, f1], [[0, 1], [0, 2]], min_length=0.0, min_angle=0.3), between=False)
    r = rep["angle"]
    assert (r.worst, r.frame, r.members, r.ok) == (-0.3, 1, (0, 0, 1), False)


def test_the_angle_names_its_joint_and_both_actuators() -> None:
    """Joint 2 carries actuators 1 (2-3) and 2 (2-4) at 0.1 rad; actuator 0 (0-1) is far
    away. The angle class names joint 2 and both actuators in order."""
    f = [[5, 5, 0.5], [6, 5, 0.5], [0, 0, 0.5], [1, 0, 0.5], [math.cos(0.1), math.sin(0.1), 0.5]]
    rep = check_trajectory(traj([f], [[0, 1], [2, 3], [2, 4]], min_angle=0.3), between=False)
    r = rep["angle"]
    assert r.worst == pytest.approx(0.1 - 0.3, abs=1e-12) and r.members == (2, 1, 2)
    assert r.where == "vertex 2 between actuator 1 (2-3) and actuator 2 (2-4)"


@pytest.mark.parametrize("named", [True, False])
def test_the_obstacle_class_names_the_actuator_then_the_obstacle(named: bool) -> None:
    """Actuator 1 (2-3) runs through the only obstacle, 0 (a cylinder at x = 2): the text
    names actuator 1 and obstacle 0 (distinct indices, so neither can stand for the other).
    A scene needs no name (a valid spec without one is checked the same)."""
    scene: dict = {"obstacles": [{"type": "cylinder", "center": [2.0, 0.0], "radius": 0.1, "height": 1.0}]}
    if named:
        scene["name"] = "t"
    f = [[0, 3, 0.5], [1, 3, 0.5], [1.5, 0, 0.5], [2.5, 0, 0.5]]
    rep = check_trajectory(traj([f], [[0, 1], [2, 3]], scene=scene, diameter=0.04), between=False)
    r = rep["obstacle"]
    assert r.members == (1, 0) and r.where == "actuator 1 (2-3) and obstacle 0"
    assert r.worst == pytest.approx(-0.02, abs=1e-9)  # distance 0 (it meets the cylinder) less the radius 0.02


# Two cases where the midpoint pre-filter of the small robots' clearance must keep the closest
# pair: pair (0, 1) is 0.1 m apart, pair (2, 3) farther but with closer "centres".
_PREFILTER_CASES = {
    # (0, 1) end to end, 0.1 apart, ends 1 four metres apart; (2, 3) 0.5 apart, ends 1 0.5 apart
    "far ends": [[0, 0, 0], [2, 0, 0], [0, 0.1, 0], [-2, 0.1, 0], [10, 0, 0], [11, 0, 0], [12, 0, 1], [11, 0, 0.5]],
    # (0, 1) collinear 4 m actuators, 0.1 apart, midpoints 4.1 apart; (2, 3) short, 0.3 apart
    "long actuators": [
        [0, 0, 0],
        [4, 0, 0],
        [4.1, 0, 0],
        [8.1, 0, 0],
        [20, 0, 0],
        [20.2, 0, 0],
        [20.1, 0.3, 0],
        [20.1, 0.5, 0],
    ],
}
_PREFILTER_EDGES = [[0, 1], [2, 3], [4, 5], [6, 7]]


@pytest.mark.parametrize("case", sorted(_PREFILTER_CASES))
@pytest.mark.parametrize("large", [False, True])
def test_clearance_keeps_the_closest_pair_whatever_the_centres(
    case: str, large: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The closest pair is (0, 1) at 0.1 m (by hand; brute force agrees), though another pair
    has closer midpoints or end points: both paths (all pairs with the midpoint pre-filter,
    and the large robots' broad phase) report it, with its text."""
    if large:
        monkeypatch.setattr(check_mod, "_ALL_PAIRS_MAX", 0)
    P = np.array(_PREFILTER_CASES[case], dtype=float)
    P[:, 2] += 1.0
    E = np.array(_PREFILTER_EDGES)
    d, pair = _brute_min_distance(P, E)
    assert pair == (0, 1) and d == pytest.approx(0.1, abs=1e-12)
    rep = check_trajectory(traj([P], E, diameter=0.05), between=False)
    r = rep["clearance"]
    assert r.worst == pytest.approx(0.1 - 0.05, abs=1e-12) and r.members == (0, 1) and r.ok
    assert r.where == "actuators 0 (0-1) and 1 (2-3)"


# --- between frames (check_between.py) ------------------------------------------------------------


def test_clearance_between_bounds_the_motion_of_both_ends() -> None:
    """Actuator 0 swings about its fixed end 1 = (2, 0): end 0 runs from y = -1 to y = 1 and at
    s = 1/2 the actuator lies on the x axis, through actuator 1 (the vertical segment at
    x = 0.5): distance 0. Both frames are 1.5/sqrt(5) = 0.67 m apart, so only a rate bound
    that counts the moving end finds the contact; dense sampling agrees."""
    z = 2.0
    f0 = [[0, -1, z], [2, 0, z], [0.5, 0, z - 1], [0.5, 0, z + 1]]
    f1 = [[0, 1, z], [2, 0, z], [0.5, 0, z - 1], [0.5, 0, z + 1]]
    P0, P1 = np.array(f0), np.array(f1)
    s = np.linspace(0.0, 1.0, 2001)
    X = P0[None] + s[:, None, None] * (P1 - P0)[None]
    dense = segment_distance(X[:, 0], X[:, 1], X[:, 2], X[:, 3]).distance
    assert dense[0] == pytest.approx(1.5 / math.sqrt(5)) and dense.min() == pytest.approx(0.0, abs=1e-12)
    rep = check_trajectory(traj([f0, f1], [[0, 1], [2, 3]], diameter=0.05))
    r = rep["clearance_between"]
    assert not r.ok and r.members == (0, 1)
    assert -0.05 - 1e-9 <= r.worst <= -0.05 + 1e-6


# A step found by a seeded random search: actuators 0 (0-1) and 1 (2-3), and two joints
# without actuators (4, 5) that move the robot's mean; every end moves differently.
_SKEW_STEP = [
    [
        [-0.97, 0.22, -0.65],
        [-0.9, 0.67, 0.21],
        [-0.95, 0.33, -0.79],
        [-0.85, 0.31, -0.78],
        [-0.87, 0.4, -0.92],
        [0.26, 0.72, 0.44],
    ],
    [
        [-2.19, 0.55, 2.3],
        [-2.12, 0.62, 2.13],
        [-0.57, -0.08, -1.55],
        [-0.48, 0.14, -1.64],
        [-1.43, 0.68, -0.36],
        [-0.07, 0.08, 1.21],
    ],
]


def test_clearance_between_never_reports_more_than_the_motion_takes() -> None:
    """The pair's distance along the step (dense sampling) is smallest at its start, 0.178 m;
    with a diameter of 0.3 m the step violates. Whatever the bound, the value reported
    between frames (a certified lower bound, or a violation found within atol) is never
    above a value the motion takes, here its start's."""
    P = np.array(_SKEW_STEP)
    s = np.linspace(0.0, 1.0, 20001)
    X = P[0][None] + s[:, None, None] * (P[1] - P[0])[None]
    dense = segment_distance(X[:, 0], X[:, 1], X[:, 2], X[:, 3]).distance
    assert int(np.argmin(dense)) == 0 and dense[0] == pytest.approx(0.1785, abs=1e-4)
    rep = check_trajectory(traj(P, [[0, 1], [2, 3]], diameter=0.3, max_length=2.0))
    r = rep["clearance_between"]
    assert not r.ok and r.members == (0, 1)
    assert dense[0] - 0.3 - 1e-3 <= r.worst <= dense[0] - 0.3 + 1e-12


def _count_calls(g, calls: list[int]):  # type: ignore[no-untyped-def]
    def counted(r: np.ndarray, s: np.ndarray) -> np.ndarray:
        calls.append(r.size)
        return g(r, s)

    return counted


def test_lipschitz_minimum_stops_at_a_bound_of_exactly_minus_atol() -> None:
    """The documented rule: halve while the bound is *below* -atol and *more than* atol below
    the row's smallest sample (dyadic values, exact). Row 0: g = 0.25 at both ends, lip
    0.5 + 2 atol: its bound is exactly -atol, so it is certified at once, its value the
    smallest sample 0.25 at s = 0 (the first of equal samples). Row 1: ends -atol and 0, lip
    3 atol: its bound, (-atol + 0 - 3 atol) / 2 = -2 atol, is exactly atol below its smallest
    sample, so it is not halved either. 4 evaluations in all."""
    atol = 2.0**-10
    ends = {0: (0.25, 0.25), 1: (-atol, 0.0)}
    lip = np.array([0.5 + 2 * atol, 3 * atol])
    calls: list[int] = []

    def g(r: np.ndarray, s: np.ndarray) -> np.ndarray:
        a = np.array([ends[int(i)][0] for i in r])
        b = np.array([ends[int(i)][1] for i in r])
        return a + s * (b - a)

    value, s_at = lipschitz_minimum(_count_calls(g, calls), lip, atol)
    assert sum(calls) == 4  # two rows, two ends each, no halving
    assert value[0] == 0.25 and s_at[0] == 0.0
    # row 1: the bound -2 atol is not certified, and no sample is below -atol (the smallest
    # is -atol itself): the value is the bound
    assert value[1] == -2 * atol and s_at[1] == 0.0


def test_lipschitz_minimum_reports_the_bound_when_the_smallest_sample_is_exactly_minus_atol() -> None:
    """max_depth 0: one interval, ends -atol and 1, lip 4: the bound (-atol + 1 - 4) / 2 is
    undecided; the smallest sample, -atol, is not below -atol (the tolerance is inclusive),
    so no violation is found and the value is the bound, -1.5 - atol / 2."""
    atol = 2.0**-10

    def g(r: np.ndarray, s: np.ndarray) -> np.ndarray:
        return -atol + s * (1.0 + atol)

    value, s_at = lipschitz_minimum(g, np.array([4.0]), atol, max_depth=0)
    assert value[0] == -1.5 - atol / 2 and s_at[0] == 0.0


def test_lipschitz_minimum_reports_the_bound_of_an_undecided_row_at_max_depth() -> None:
    """g = 0 with lip 1 and max_depth 4: after 4 halvings every interval is 1/16 wide and
    its bound -1/32 is still below -atol (2^-10) and more than atol below the samples (0):
    the row stays undecided, and its value must be that certified bound, -1/32, never the
    sample 0 (which would certify a minimum nobody proved)."""
    calls: list[int] = []
    value, s_at = lipschitz_minimum(_count_calls(lambda r, s: np.zeros(r.size), calls), np.array([1.0]), 2.0**-10, 4)
    assert value[0] == -1.0 / 32 and s_at[0] == 0.0
    assert sum(calls) == 2 + 1 + 2 + 4 + 8  # ends, then the midpoints of depths 0..3


@pytest.mark.parametrize(("slope", "s_min"), [(1.0, 0.0), (-1.0, 1.0), (0.0, 0.0)])
def test_lipschitz_minimum_reports_the_parameter_of_the_smallest_sample(slope: float, s_min: float) -> None:
    """g = 0.5 + slope (s - 1/2) with lip 10 (so it is halved): the minimum is at s = 0
    rising, s = 1 falling; a constant g is smallest everywhere, and the first sample,
    s = 0, is the one named (ties name the first)."""
    value, s_at = lipschitz_minimum(lambda r, s: 0.5 + slope * (s - 0.5), np.array([10.0]), 1e-6)
    assert s_at[0] == s_min
    assert value[0] == pytest.approx(0.5 - abs(slope) / 2, abs=1e-15)


def test_straight_line_rates_of_still_and_degenerate_actuators() -> None:
    """Step 0 (dt = 0.5): actuator 0 stretches from 1 m to 2 m along itself, |dL/dt| = 2 m/s;
    actuator 1 (2-3, both ends at one point, not moving) has no rate: 0. Step 1 with
    duration 0 and step 2 with a negative one: the moving actuator is infinitely fast,
    the still ones still 0. A rate is never negative."""
    P0 = np.array([[[0, 0, 0], [1, 0, 0], [3, 3, 3], [3, 3, 3]]] * 3, dtype=float)
    P1 = P0.copy()
    P1[:, 1] = [2, 0, 0]
    rate = straight_line_rates(P0, P1, np.array([[0, 1], [2, 3]]), np.array([0.5, 0.0, -0.5]))
    assert rate.tolist() == [[2.0, 0.0], [math.inf, 0.0], [math.inf, 0.0]]


def test_segment_pair_distance_of_short_nearly_parallel_segments() -> None:
    """Two 1 cm segments in the planes z = 0 and z = 1e-4, crossing (seen from above) at
    their midpoints at 0.009 rad: the distance is exactly the 1e-4 between the planes, at
    the midpoints; an end is farther (by ~1e-5 m). The parallel threshold is relative to
    the segments' lengths, so 1 cm segments at 0.009 rad are not treated as parallel."""
    half, ang = 0.005, 0.009
    p, q = np.array([[-half, 0, 0]]), np.array([[half, 0, 0]])
    dirv = np.array([math.cos(ang), math.sin(ang), 0.0])
    r, w = np.array([[0, 0, 1e-4]]) - half * dirv, np.array([[0, 0, 1e-4]]) + half * dirv
    d = segment_pair_distance(p, q, r, w)
    s = np.linspace(0, 1, 4001)
    ends = min(
        float(np.min(np.linalg.norm(p + s[:, None] * (q - p) - r, axis=1))),
        float(np.min(np.linalg.norm(r + s[:, None] * (w - r) - p, axis=1))),
    )
    assert ends > 1e-4 + 5e-6  # the boundary alone would be 5 um off
    assert d[0] == pytest.approx(1e-4, abs=1e-12)


# --- the ground during rolls (check_between._ground) ---------------------------------------------

# A tetrahedron on the slope h = x + y / 2, rolled about the axis parallel to y through
# (0, *, ZC). Joint 2, at y = 0.5 (h + 0.25) and 0.3 m from the axis in the xz plane, passes
# the point of its circle deepest into the slope (direction (1, -1)/sqrt 2):
# g = ZC - 0.25 - 0.3 sqrt 2 = -0.01 m. The slope rises along the axis too, so a joint's
# position along the axis matters.
_R2, _ZC, _HALF = 0.3, 0.3 * math.sqrt(2) - 0.01 + 0.25, 1.0
_SLOPE = {"type": "slope", "gradient": [1.0, 0.5]}


def _roll_tet(phi: float) -> np.ndarray:
    """The tetrahedron turned by ``phi`` about the axis (joint 2 then at angle
    ``-pi/4 - 1 + phi`` in the xz plane, from +x toward +z)."""
    a = -math.pi / 4 - _HALF
    body = np.array([[0, 0, 0], [0, 1, 0], [_R2 * math.cos(a), 0.5, _R2 * math.sin(a)], [0.02, 0.5, 0.05]])
    c, s = math.cos(phi), math.sin(phi)
    turn = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])  # (x, z) at angle a -> a + phi
    return body @ turn.T + [0, 0, _ZC]


def _dense_ground(frames: list[np.ndarray], angles: list[float]) -> tuple[float, int, int]:
    """Smallest z - h over every joint's arc, by rotating frame k by s * angle (scipy)."""
    best, at_vertex, at_step = math.inf, -1, -1
    for k, ang in enumerate(angles):
        for s in np.linspace(0, 1, 4001):
            rot = Rotation.from_rotvec([0, -s * ang, 0])  # about +y, turning x toward -z
            p = (frames[k] - [0, 0, _ZC]) @ rot.as_matrix().T + [0, 0, _ZC]
            g = p[:, 2] - p[:, 0] - 0.5 * p[:, 1]
            if g.min() < best:
                best, at_vertex, at_step = float(g.min()), int(np.argmin(g)), k
    return best, at_vertex, at_step


TET_E = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]


def test_the_rotation_helper_matches_the_body() -> None:
    """Turning frame 0 by 2 rad with the reference rotation gives the rolled body."""
    rot = Rotation.from_rotvec([0, -2 * _HALF, 0])
    p = (_roll_tet(0) - [0, 0, _ZC]) @ rot.as_matrix().T + [0, 0, _ZC]
    assert np.allclose(p, _roll_tet(2 * _HALF), atol=1e-12)


def test_a_roll_on_a_slope_that_dips_into_it_between_its_frames() -> None:
    """Three rolls: none (the same frame), 0.1 rad, then 2 rad during which joint 2 dips
    1 cm into the slope although both frames are clear (by hand; dense sampling of the
    rotation agrees). The dip is found, within atol of the true minimum, named at joint 2
    0.9 rad into the third roll (it starts 0.1 rad on, the deepest point is 1 rad on)."""
    frames = [_roll_tet(0.0), _roll_tet(0.0), _roll_tet(0.1), _roll_tet(0.1 + 2 * _HALF)]
    true_min, vertex, step = _dense_ground(frames[:-1], [0.0, 0.1, 2 * _HALF])
    assert true_min == pytest.approx(-0.01, abs=1e-7) and (vertex, step) == (2, 2)
    g_frames = [float(np.min(f[:, 2] - f[:, 0] - 0.5 * f[:, 1])) for f in frames]
    assert min(g_frames) > 0.05
    t = traj(frames, TET_E, terrain=_SLOPE, rolled=np.array([False, True, True, True]), format_version=2)
    r = check_trajectory(t)["ground_between"]
    assert not r.ok and r.members == (2,) and r.frame == 2
    assert true_min - 1e-9 <= r.worst <= true_min + 1e-6
    # the named sample is within atol of the minimum in g, so within sqrt(2 atol / (0.3 sqrt 2))
    # = 2.2e-3 rad of the deepest point, 0.9 rad into the roll
    found = re.fullmatch(r"vertex 2 during the roll \(at (\S+) of 2\.0000 rad\), between frames 2 and 3", r.where)
    assert found is not None and abs(float(found.group(1)) - 0.9) <= 2.2e-3


@pytest.mark.parametrize(("terrain", "lip_h"), [(None, 0.0), (_SLOPE, math.hypot(1.0, 0.5))])
def test_a_roll_is_bisected_with_the_documented_rate_bound(terrain, lip_h: float, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """The arc check's rate bound is |r_perp| theta (1 + Lip(h)) (module notes): joints 0, 1
    on the axis have r_perp 0; joint 2 is 0.3 m from it; joint 3 at (0.02, 0.05) from it.
    Too small a bound is unsound, a larger one halves for nothing."""
    seen: list[np.ndarray] = []
    real = between_mod.lipschitz_minimum

    def spy(g, lip, atol, max_depth=between_mod.MAX_DEPTH):  # type: ignore[no-untyped-def]
        seen.append(np.array(lip))
        return real(g, lip, atol, max_depth)

    monkeypatch.setattr(between_mod, "lipschitz_minimum", spy)
    theta = 0.5
    frames = [_roll_tet(0.0), _roll_tet(theta)]
    t = traj(frames, TET_E, terrain=terrain, rolled=np.array([False, True]), format_version=2)
    check_trajectory(t)
    (lip,) = seen
    expected = np.array([0.0, 0.0, _R2, math.hypot(0.02, 0.05)]) * theta * (1.0 + lip_h)
    assert np.allclose(lip, expected, rtol=1e-9, atol=1e-12)


def test_a_half_turn_roll_gives_no_nan_and_the_next_roll_is_checked() -> None:
    """Six joints at (+-0.3, 0, 0), (0, +-0.5, 0), (0, 0, +-0.2) about (0, 0, 0.45), turned
    by pi about z: the fitted rotation is diag(-1, -1, 1) exactly, whose antisymmetric part
    (zero) gives no axis. Whatever the checker does with it, no value is NaN and numpy warns
    of nothing; and the roll after it (1.2 rad about the x axis through the centre, taking
    joint 2, now at y = -0.5, 1.5 cm under the ground) is still checked: its dip is found
    within atol of dense sampling."""
    centre = np.array([0, 0, 0.45])
    A = np.array([[0.3, 0, 0], [-0.3, 0, 0], [0, 0.5, 0], [0, -0.5, 0], [0, 0, 0.2], [0, 0, -0.2]]) + centre
    B = A * [-1, -1, 1]
    turn = Rotation.from_rotvec([1.2, 0, 0])
    C = (B - centre) @ turn.as_matrix().T + centre
    E = [[0, 2], [0, 3], [1, 2], [1, 3], [4, 0], [5, 1]]
    R, _, _ = between_mod._kabsch(A, B)
    assert np.array_equal(R, np.diag([-1.0, -1.0, 1.0]))
    dense = min(
        float(np.min(((B - centre) @ Rotation.from_rotvec([1.2 * s, 0, 0]).as_matrix().T + centre)[:, 2]))
        for s in np.linspace(0, 1, 4001)
    )
    assert dense == pytest.approx(0.45 - 0.5 * math.sin(1.2), abs=1e-12)  # joint 2, at the roll's end
    t = traj([A, B, C], E, rolled=np.array([False, True, True]), format_version=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rep = check_trajectory(t)
    assert not any(math.isnan(c.worst) for c in rep.results)
    r = rep["ground_between"]
    assert not r.ok and r.frame == 1 and r.members == (2,)
    assert dense - 1e-9 <= r.worst <= dense + 1e-6


@pytest.mark.parametrize("length", [0.01, 1.0, 10.0])
def test_segment_pair_distance_of_nearly_parallel_crossing_segments(length: float) -> None:
    """Two segments of one length in the planes z = 0 and z = gap, crossing (seen from above)
    at angles from 0 to 0.1 rad, the crossing anywhere inside both, turned and moved at
    random: the distance is exactly the gap (by hand). The checker's distance is never
    below it (beyond rounding) and at most 5e-8 of the length above it (Cramer's rule alone
    was off by 1.4e-6 m for 1 m segments at 4e-6 rad; a parallel threshold of 1e-12 a c by
    up to 5e-7 of the length)."""
    rng = np.random.default_rng(7)
    half = length / 2
    excess = []
    for ang in np.concatenate([[0.0], np.geomspace(1e-12, 0.1, 120)]):
        for off in np.linspace(-0.45, 0.45, 7) * length:
            gap = float(rng.choice([0.0, 0.02 * length]))
            dirv = np.array([math.cos(ang), math.sin(ang), 0.0])
            pts = np.array(
                [[-half + off, 0, 0], [half + off, 0, 0], -half * dirv + [0, 0, gap], half * dirv + [0, 0, gap]]
            )
            turn = Rotation.random(random_state=rng).as_matrix()
            p, q, r, w = (pts @ turn.T + rng.normal(size=3))[:, None, :]
            excess.append(float(segment_pair_distance(p, q, r, w)[0]) - gap)
    assert min(excess) >= -1e-14 * max(1.0, length)
    assert max(excess) <= 5e-8 * length
