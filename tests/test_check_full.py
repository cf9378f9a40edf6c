"""The independent checker's strength, part 2 (issue 22, the full mutation run of session 4).

Properties the survivors of the full run of the ``checker`` module broke. As in
``test_check_strength.py`` every expected value comes from an independent route: brute
force over every pair with the constraint layer's segment distance, dense sampling of the
straight motion, or a hand-built case whose answer is derived by hand.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from larkit.check import check_trajectory
from larkit.check_common import _near_pairs
from larkit.constraints import segment_distance
from larkit.trajectory import Trajectory
from test_check_strength import traj as strength_traj


def traj(frames, edges, **kw) -> Trajectory:
    """test_check_strength's trajectory, with actuators down to 1 cm."""
    return strength_traj(frames, edges, **{"min_length": 0.01, **kw})


def _brute_pairs(pos: np.ndarray, edges: np.ndarray, radius: float) -> set[tuple[int, int]]:
    """Every disjoint actuator pair closer than ``radius``, by the constraint layer's segment distance."""
    m = edges.shape[0]
    a, b = np.triu_indices(m, 1)
    disjoint = np.array([not set(edges[i]) & set(edges[j]) for i, j in zip(a, b, strict=True)], dtype=bool)
    a, b = a[disjoint], b[disjoint]
    d = segment_distance(pos[edges[a, 0]], pos[edges[a, 1]], pos[edges[b, 0]], pos[edges[b, 1]]).distance
    return set(zip(a[d < radius].tolist(), b[d < radius].tolist(), strict=True))


# --- the large robots' pair search (check_common._near_pairs) -------------------------------------


@pytest.mark.parametrize(("length", "gap", "radius"), [(1.0, 0.25, 0.3), (1.0, 0.29, 0.3), (0.2, 0.25, 0.3)])
def test_near_pairs_finds_a_parallel_pair_closer_than_a_radius_beyond_the_spacing(
    length: float, gap: float, radius: float
) -> None:
    """Two parallel actuators ``gap`` apart, samples facing each other: the samples are
    exactly ``gap`` apart, so the search must query at least ``radius`` (plus the spacing),
    for a radius near, or larger than, the spacing ``h = length / 2``."""
    pos = np.array([[0, 0, 0], [length, 0, 0], [0, gap, 0], [length, gap, 0], [5, 5, 5], [5 + length, 5, 5]])
    edges = np.array([[0, 1], [2, 3], [4, 5]])
    assert _brute_pairs(pos, edges, radius) == {(0, 1)}
    assert _near_pairs(pos, edges, radius).tolist() == [[0, 1]]


@pytest.mark.parametrize("first", [True, False])
def test_near_pairs_samples_reach_both_ends_of_every_actuator(first: bool) -> None:
    """An actuator's end ``b`` 0.09 m from another actuator whose own samples (0.5 m apart)
    straddle the closest point: found only if every actuator, the first one included, is
    sampled at both its ends (a radius of 0.1 m; the spacing h = 0.5 m)."""
    near = [[0, 0, 0], [1, 0, 0]]  # its end (1, 0, 0) is 0.09 m from the other actuator
    other = [[1.09, -0.25, 0], [1.09, 0.75, 0]]  # samples at y = -0.25, 0.25, 0.75
    pos = np.array(near + other if first else other + near, dtype=float)
    edges = np.array([[0, 1], [2, 3]]) if first else np.array([[2, 3], [0, 1]])
    assert _brute_pairs(pos, edges, 0.1) == {(0, 1)}
    assert _near_pairs(pos, edges, 0.1).tolist() == [[0, 1]]


@pytest.mark.parametrize("seed", range(3))
def test_near_pairs_keeps_every_pair_for_radii_around_the_spacing(seed: int) -> None:
    """Random lattices of short actuators, radii from a tenth of the sample spacing to
    three times it: every disjoint pair closer than the radius is returned (brute force)."""
    rng = np.random.default_rng(100 + seed)
    n = 40
    pos = rng.random((n, 3)) * 2.0
    edges = np.unique(np.sort(rng.integers(0, n, size=(200, 2)), axis=1), axis=0)
    edges = edges[edges[:, 0] != edges[:, 1]][:80]
    h = float(np.median(np.linalg.norm(pos[edges[:, 1]] - pos[edges[:, 0]], axis=1))) / 2
    found = 0
    for radius in (0.1 * h, 0.6 * h, 1.0 * h, 1.4 * h, 3.0 * h):
        must = _brute_pairs(pos, edges, radius)
        got = set(map(tuple, _near_pairs(pos, edges, radius).tolist()))
        assert must <= got, radius
        found += len(must)
    assert found > 0


# --- between frames on the large robots' path (check_between._clearance_between_large) ----------


def _short_pair(z0: float, z1: float) -> tuple[list, list]:
    """Actuator 0-1 (0.02 m along x at z = 1) and 2-3 (0.02 m along y under it at height
    ``z0``, moving to ``z1``): short actuators, so the pair search's spacing is 0.01 m."""
    A = [[0, 0, 1.0], [0.02, 0, 1.0]]
    return [*A, [0.01, -0.01, z0], [0.01, 0.01, z0]], [*A, [0.01, -0.01, z1], [0.01, 0.01, z1]]


def test_large_path_reach_is_the_step_to_the_next_frame(monkeypatch: pytest.MonkeyPatch) -> None:
    """Actuator 2-3 rises 0.8 m through actuator 0-1 and back (frames 0, 1, 0): both steps
    cross, so both are found. The first step's reach must come from frame 1, not from the
    frame before it (for step 0 the last frame, equal to frame 0: no motion, no reach)."""
    import larkit.check_common as common

    monkeypatch.setattr(common, "_ALL_PAIRS_MAX", 0)
    f0, f1 = _short_pair(0.6, 1.4)
    r = check_trajectory(traj([f0, f1, f0], [[0, 1], [2, 3]]))["clearance_between"]
    # the pair meets (distance 0) half way through each step
    assert not r.ok and r.n_violations == 2 and r.frame == 0 and r.members == (0, 1)
    assert r.worst == pytest.approx(-0.05, abs=1e-6)


def test_large_path_keeps_a_pair_at_the_edge_of_its_reach(monkeypatch: pytest.MonkeyPatch) -> None:
    """With a coarse tolerance (atol 0.1 m, diameter 0.5 m) the pair search may not shrink
    its radius below ``diameter + reach``: actuator 2-3 starts 0.6 m under 0-1 and rises
    0.24 m (reach 0.48 m), ending 0.36 m away, a violation of 0.14 m > atol; brute force on
    the densely sampled step agrees with the all-pairs path."""
    import larkit.check_common as common

    f0, f1 = _short_pair(0.4, 0.64)
    t = traj([f0, f1], [[0, 1], [2, 3]], diameter=0.5)
    small = check_trajectory(t, 0.1)["clearance_between"]
    monkeypatch.setattr(common, "_ALL_PAIRS_MAX", 0)
    large = check_trajectory(t, 0.1)["clearance_between"]
    s = np.linspace(0.0, 1.0, 1001)[:, None, None]
    Q = np.asarray(f0)[None] + s * (np.asarray(f1) - np.asarray(f0))[None]
    brute = float(np.min(segment_distance(Q[:, 0], Q[:, 1], Q[:, 2], Q[:, 3]).distance)) - 0.5
    assert brute == pytest.approx(0.36 - 0.5, abs=1e-9)
    for r in (small, large):
        assert not r.ok and r.n_violations == 1 and r.members == (0, 1)
        assert r.worst == pytest.approx(brute, abs=1e-9)  # the minimum is at the step's end, a sample


def test_large_path_at_zero_tolerance(monkeypatch: pytest.MonkeyPatch) -> None:
    """``atol = 0`` is a valid tolerance (every value must be >= 0): the large robots'
    path checks the crossing of the first test here with it, the same as all pairs."""
    import larkit.check as check_mod
    import larkit.check_common as common

    f0, f1 = _short_pair(0.6, 1.4)
    t = traj([f0, f1], [[0, 1], [2, 3]])
    small = check_trajectory(t, 0.0)
    monkeypatch.setattr(common, "_ALL_PAIRS_MAX", 0)
    monkeypatch.setattr(check_mod, "_ALL_PAIRS_MAX", 0)
    monkeypatch.setattr(check_mod, "_near_pairs", _bounded(check_mod._near_pairs))
    large = check_trajectory(t, 0.0)
    for rep in (small, large):  # the frames are 0.4 m apart: clear
        assert rep["clearance"].ok and rep["clearance"].worst == pytest.approx(0.4 - 0.05, abs=1e-12)
    for r in (small["clearance_between"], large["clearance_between"]):
        assert not r.ok and r.n_violations == 1 and r.members == (0, 1)
        assert r.worst == pytest.approx(-0.05, abs=1e-12)  # they meet at s = 0.5, a sample


# --- joint angles between frames (check_between._angles_between) ---------------------------------


def _angle_dip(L: float, s_star: float, depth: float, moving_first: bool) -> Trajectory:
    """Joint 0 with an actuator to joint 1 (fixed, along +x, length L) and one to joint 2,
    which moves on a straight line at height ``depth`` across the x axis at ``s_star``: the
    angle is smallest, ``atan(depth / L)`` by hand, at ``s_star``; both ends open wide.
    ``moving_first``: the moving actuator is actuator 0 (the first of the joint's pair)."""
    a, b = 2.0 * L * s_star, 2.0 * L * (1 - s_star)
    base = [[0, 0, 1.0], [L, 0, 1.0]]
    f0, f1 = [*base, [L, -a, 1.0 + depth]], [*base, [L, b, 1.0 + depth]]
    edges = [[0, 2], [0, 1]] if moving_first else [[0, 1], [0, 2]]
    return traj([f0, f1], edges, min_angle=0.3, max_length=50.0, min_length=0.01)


@pytest.mark.parametrize("moving_first", [True, False])
@pytest.mark.parametrize("L", [0.2, 5.0])
def test_an_angle_closing_between_samples_whichever_actuator_moves(moving_first: bool, L: float) -> None:
    """The rate bound of a joint angle must count the motion of both actuators, each divided
    by its own smallest length: the minimum (at the non-dyadic s = 1/3) is found and valued
    exactly (by hand) whether the moving actuator is the first or the second of the pair,
    short or long."""
    s_star = 1.0 / 3.0
    depth = 0.1 * L * math.tan(0.3)
    rep = check_trajectory(_angle_dip(L, s_star, depth, moving_first))
    assert rep["angle"].ok  # both frames open wide
    r = rep["angle_between"]
    assert not r.ok and r.members == (0, 0, 1)
    assert r.worst == pytest.approx(math.atan(depth / L) - 0.3, abs=1e-6)
    assert f"at s={s_star:.3f}, between frames 0 and 1" in r.where
    assert r.unit == "rad"


def _counting(monkeypatch: pytest.MonkeyPatch, limit: int = 100_000) -> list[int]:
    """Count the rows ``lipschitz_minimum`` evaluates in ``check_between`` (raising past
    ``limit``, so that a runaway bisection fails at once instead of running for minutes)."""
    import larkit.check_between as cb

    calls: list[int] = []
    orig = cb.lipschitz_minimum

    def spy(g, lip, atol, max_depth=cb.MAX_DEPTH):  # type: ignore[no-untyped-def]
        def counted(r: np.ndarray, s: np.ndarray) -> np.ndarray:
            calls.append(r.size)
            if sum(calls) > limit:
                raise AssertionError(f"more than {limit} evaluations: a runaway bisection")
            return g(r, s)

        return orig(counted, lip, atol, max_depth)

    monkeypatch.setattr(cb, "lipschitz_minimum", spy)
    return calls


def test_a_joint_angle_at_an_actuator_through_zero_length_is_not_bisected(monkeypatch: pytest.MonkeyPatch) -> None:
    """Actuator 0-1 shrinks through zero length (its end passes through joint 0): the rate
    bound of its joint angles is infinite, so the row is undecided at once (reported as the
    violation it may be), never halved 24 times (2^24 evaluations). The angle there is
    sampled as 0 (a zero-length actuator has no direction): worst = -min_angle."""
    calls = _counting(monkeypatch)
    f0 = [[0, 0, 0.5], [1, 0, 0.5], [0, 1, 0.5]]
    f1 = [[0, 0, 0.5], [-1, 0, 0.5], [0, 1, 0.5]]
    r = check_trajectory(traj([f0, f1], [[0, 1], [0, 2]], min_angle=0.2, min_length=0.0))["angle_between"]
    assert not r.ok and r.members == (0, 0, 1)
    assert r.worst == -math.inf or r.worst == pytest.approx(-0.2)
    assert sum(calls) <= 10  # the ends of the one angle row, and the ground's and clearance's (none)


def _still(u: np.ndarray, w: np.ndarray) -> Trajectory:
    """Joint 0 at the origin with actuators to ``u`` and ``w``, held still for one step
    (the ground is switched off: the joints may sit below z = 0)."""
    f = [[0.0, 0.0, 0.0], list(u), list(w)]
    return traj([f, f], [[0, 1], [0, 2]], min_angle=0.2, extra={"ground": np.array([False])})


@pytest.mark.parametrize(("sign", "angle"), [(2.0, 0.0), (-1.0, math.pi)])
def test_joint_angles_of_parallel_actuators_are_0_or_pi_despite_round_off(sign: float, angle: float) -> None:
    """Two actuators at a joint along the same line, the same way (angle 0) or opposite
    ways (angle pi): with this direction the cosine rounds to 1 + 2e-16 (or -1 - 2e-16), out
    of arccos's domain; both the frame check and the check between frames still report the
    angle, 0 or pi, not NaN."""
    u = np.array([1.304, 0.947, -0.704])
    w = sign * u
    cos = np.sum(u * w) / (np.linalg.norm(u) * np.linalg.norm(w))
    assert abs(cos) > 1.0  # the round-off the checker must absorb
    rep = check_trajectory(_still(u, w))
    for name in ("angle", "angle_between"):
        r = rep[name]
        assert r.worst == pytest.approx(angle - 0.2, abs=1e-7), name
        assert r.ok == (angle > 0) and r.members == (0, 0, 1), name


# --- clearance between frames: the pair's rate bound (check_between._refine_pairs) ----------------


@pytest.mark.parametrize("shift", [[100.0, 0.0, 0.0], [0.0, -30.0, 7.0]])
def test_a_pair_translated_together_is_certified_from_its_two_ends(
    shift: list[float], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two parallel actuators 0.3 m apart (diameter 0.05) carried together by a long
    translation: the distance never changes, and a translation common to the pair moves no
    distance, so the pair's rate bound is 0 and the pair is certified from the step's two
    ends (two evaluations), at its exact clearance 0.25 m."""
    calls = _counting(monkeypatch)
    f0 = np.array([[0, 0, 1.0], [1, 0, 1.0], [0, 0.3, 1.0], [1, 0.3, 1.0]])
    f1 = f0 + np.array(shift)
    r = check_trajectory(traj([f0, f1], [[0, 1], [2, 3]]))["clearance_between"]
    assert r.ok and r.members == (0, 1) and r.worst == pytest.approx(0.25, abs=1e-12)
    assert calls == [1, 1]  # the pair's row at s = 0 and s = 1; nothing halved


# --- the ground during a roll (check_between._ground, _arc_text) ---------------------------------


def test_a_roll_below_the_ground_says_where_along_the_arc() -> None:
    """A rigid rotation by 120 degrees about the horizontal axis y = 0, z = 0.5, that
    passes a joint below the ground: the text names the lowest joint and the angle turned
    when it is lowest (of 2.0944 rad), as dense sampling of each joint's arc finds them."""
    h = 0.5
    mid = np.array([[0, -0.1, -0.2], [1, -0.1, -0.2], [0.5, 0.1, -0.25], [0.5, 0, 0.2]])

    def rot(P: np.ndarray, phi: float) -> np.ndarray:
        c, s = math.cos(phi), math.sin(phi)
        R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
        return (P - [0, 0, h]) @ R.T + [0, 0, h]

    f0, f1 = rot(mid, -math.pi / 3), rot(mid, math.pi / 3)
    E = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    rep = check_trajectory(traj([f0, f1], E, rolled=np.array([False, True]), max_length=3.0, format_version=2))
    r = rep["ground_between"]
    phis = np.linspace(-math.pi / 3, math.pi / 3, 200_001)
    z = np.stack([h + np.cos(phis) * (p[2] - h) + np.sin(phis) * p[1] for p in mid])  # (4, phis)
    v, at = np.unravel_index(np.argmin(z), z.shape)
    assert not r.ok and r.members == (v,) and r.worst == pytest.approx(z.min(), abs=1e-6)
    head = f"vertex {v} during the roll (at "
    assert r.where.startswith(head) and r.where.endswith(" of 2.0944 rad), between frames 0 and 1")
    turned = float(r.where[len(head) :].split()[0])
    assert turned == pytest.approx(phis[at] + math.pi / 3, abs=2e-3)


# --- clearance in the frames (check._clearance) ---------------------------------------------------

# Two parallel actuators exactly 0.25 m apart (binary fractions: every distance is exact).
_PARALLEL = [[0, 0, 1.0], [1, 0, 1.0], [0, 0.25, 1.0], [1, 0.25, 1.0]]


def _paths(monkeypatch: pytest.MonkeyPatch, t: Trajectory, atol: float, **kw) -> list:
    """The frame clearance of ``t`` on the all-pairs path (batches of every frame and of one
    frame) and on the large robots' path, in that order."""
    import larkit.check as check_mod

    out = [check_trajectory(t, atol, between=False, **kw)["clearance"]]
    with monkeypatch.context() as mp:
        mp.setattr(check_mod, "_BATCH", 1)
        out.append(check_trajectory(t, atol, between=False, **kw)["clearance"])
    with monkeypatch.context() as mp:
        mp.setattr(check_mod, "_ALL_PAIRS_MAX", 0)
        mp.setattr(check_mod, "_near_pairs", _bounded(check_mod._near_pairs))
        out.append(check_trajectory(t, atol, between=False, **kw)["clearance"])
    return out


def _bounded(search, limit: int = 50):  # type: ignore[no-untyped-def]
    """``search`` (the pair search), refusing a call past ``limit`` per frame check: a
    search radius that stops growing fails the test at once instead of looping."""
    calls: list[float] = []

    def bounded(pos, edges, radius):  # type: ignore[no-untyped-def]
        calls.append(radius)
        if len(calls) > limit:
            raise AssertionError(f"more than {limit} pair searches: the search radius does not grow")
        return search(pos, edges, radius)

    bounded.calls = calls  # type: ignore[attr-defined]
    return bounded


@pytest.mark.parametrize(("atol", "ok"), [(0.25, True), (0.125, False)])
def test_clearance_exactly_at_the_tolerance_is_satisfied(atol: float, ok: bool, monkeypatch) -> None:
    """``g = d - diameter = -0.25`` exactly: satisfied at ``atol = 0.25`` (``g >= -atol``),
    violated (and counted, once a frame) at 0.125, on every path."""
    t = traj([_PARALLEL, _PARALLEL], [[0, 1], [2, 3]], diameter=0.5)
    for r in _paths(monkeypatch, t, atol):
        assert r.worst == -0.25 and r.ok == ok and r.n_violations == (0 if ok else 2), r
        assert (r.frame, r.members) == (0, (0, 1))


def test_clearance_ties_report_the_first_frame_whatever_the_batching(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same closest pair in frames 0, 1 and 2 (then frame 3 farther): every path names
    frame 0, the first frame of the worst value, as an argmin over all frames does."""
    far = [[0, 0, 1.0], [1, 0, 1.0], [0, 0.5, 1.0], [1, 0.5, 1.0]]
    t = traj([_PARALLEL, _PARALLEL, _PARALLEL, far], [[0, 1], [2, 3]])
    for r in _paths(monkeypatch, t, 1e-6):
        assert r.worst == pytest.approx(0.2, abs=1e-15) and r.frame == 0 and r.members == (0, 1), r


def test_clearance_of_point_like_actuators(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two actuators of zero length (both ends at one point), 1 m apart: their clearance
    is the distance of the two points less the diameter, on every path."""
    f = [[0, 0, 1.0], [0, 0, 1.0], [1, 0, 1.0], [1, 0, 1.0]]
    t = traj([f, f], [[0, 1], [2, 3]], min_length=0.0)
    for r in _paths(monkeypatch, t, 1e-6):
        assert r.worst == pytest.approx(1.0 - 0.05, abs=1e-15) and r.ok and r.members == (0, 1), r


def test_clearance_counts_every_violation_within_a_coarse_tolerance(monkeypatch: pytest.MonkeyPatch) -> None:
    """atol 0.1 m, diameter 0.5 m: actuator 2-3 0.05 m from 0-1, actuator 4-5 0.3 m from it
    and 0.35 m from 2-3 (short actuators, 0.02 m): all three pairs violate by more than
    atol in both frames, so each path counts 6 (brute force: the constraint layer's distances)."""
    A = [[0, 0, 1.0], [0.02, 0, 1.0]]
    f = [*A, [0.01, -0.01, 0.95], [0.01, 0.01, 0.95], [0.01, -0.01, 1.3], [0.01, 0.01, 1.3]]
    P = np.asarray(f)
    d = segment_distance(P[[0, 0, 2]], P[[1, 1, 3]], P[[2, 4, 4]], P[[3, 5, 5]]).distance
    np.testing.assert_allclose(d, [0.05, 0.3, 0.35], atol=1e-12)
    t = traj([f, f], [[0, 1], [2, 3], [4, 5]], diameter=0.5)
    for r in _paths(monkeypatch, t, 0.1):
        assert r.n_violations == 2 * int(np.sum(d - 0.5 < -0.1)) == 6, r
        assert r.worst == pytest.approx(0.05 - 0.5, abs=1e-12) and (r.frame, r.members) == (0, (0, 1))


def test_large_path_search_radius_grows_to_a_far_pair(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two actuators 10 m apart on the large robots' path: the search radius grows (by a
    factor 4 from max(diameter, 1 mm)) until it holds the pair, in a few searches, and the
    clearance is exact; the note says which path checked it."""
    import larkit.check as check_mod

    spy = _bounded(check_mod._near_pairs)
    calls = spy.calls  # type: ignore[attr-defined]
    monkeypatch.setattr(check_mod, "_ALL_PAIRS_MAX", 0)
    monkeypatch.setattr(check_mod, "_near_pairs", spy)
    f = [[0, 0, 1.0], [1, 0, 1.0], [0, 10.0, 1.0], [1, 10.0, 1.0]]
    rep = check_trajectory(traj([f], [[0, 1], [2, 3]]), between=False)
    r = rep["clearance"]
    assert r.ok and r.worst == pytest.approx(10.0 - 0.05, abs=1e-12) and r.members == (0, 1)
    assert len(calls) <= 8 and calls == sorted(calls)
    assert "clearance on 2 actuators: own broad phase (sampled k-d tree) per frame" in rep.notes


def test_the_path_switches_at_the_pair_count(monkeypatch: pytest.MonkeyPatch) -> None:
    """``_ALL_PAIRS_MAX`` is the largest number of actuator pairs (``m (m - 1) / 2``, here
    3 for 3 actuators) checked on all pairs: at 3 no note, at 2 the large path's note; the
    same values either way."""
    import larkit.check as check_mod

    f = [[0, 0, 1.0], [1, 0, 1.0], [0, 0.3, 1.0], [1, 0.3, 1.0], [0, 0.6, 1.0], [1, 0.6, 1.0]]
    t = traj([f], [[0, 1], [2, 3], [4, 5]])
    got = {}
    for limit in (3, 2):
        monkeypatch.setattr(check_mod, "_ALL_PAIRS_MAX", limit)
        rep = check_trajectory(t, between=False)
        got[limit] = (rep["clearance"].worst, rep["clearance"].members, rep.notes)
    assert got[3][2] == [] and got[2][2] == ["clearance on 3 actuators: own broad phase (sampled k-d tree) per frame"]
    assert got[3][:2] == got[2][:2] and got[3][0] == pytest.approx(0.3 - 0.05, abs=1e-12)


def test_no_pair_to_check_is_named_and_empty() -> None:
    """One actuator: no pair without a shared joint; the class is reported at frame 0, in
    metres, worst inf, ok."""
    c = check_trajectory(traj([[[0, 0, 1.0], [1, 0, 1.0]]], [[0, 1]]))["clearance"]
    assert (c.name, c.worst, c.frame, c.members, c.ok, c.n_violations, c.unit) == (
        "clearance",
        math.inf,
        0,
        (),
        True,
        0,
        "m",
    )
    assert c.where == "no pair of actuators without a shared joint"


# --- rigid rolls (check_between._rolls) ------------------------------------------------------------

TET = np.array([[0, 0, 0.0], [1, 0, 0], [0.5, 0.8, 0.3], [0.5, 0.3, 0.8]])  # 0-1 on the ground, 2 in the air
TET_E = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]


def _rot_x(P: np.ndarray, phi: float, h: float = 0.0) -> np.ndarray:
    """``P`` turned by ``phi`` about the line y = 0, z = h (parallel to x)."""
    c, s = math.cos(phi), math.sin(phi)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return (np.asarray(P) - [0, 0, h]) @ R.T + [0, 0, h]


def _rolls(frames: list, terrain=None, atol: float = 1e-6):  # type: ignore[no-untyped-def]
    """Check ``frames`` (format 2), every odd frame a roll from the one before."""
    rolled = np.arange(len(frames)) % 2 == 1
    t = traj(frames, TET_E, rolled=rolled, format_version=2, terrain=terrain, max_length=3.0)
    return check_trajectory(t, atol)


def _fit_residual(A: np.ndarray, B: np.ndarray) -> float:
    """Largest distance of a joint of ``B`` from ``A`` moved by the best proper rotation and
    translation, by scipy's own solution of Wahba's problem (not the checker's SVD)."""
    from scipy.spatial.transform import Rotation

    rot, _ = Rotation.align_vectors(B - B.mean(axis=0), A - A.mean(axis=0))
    fitted = (A - A.mean(axis=0)) @ rot.as_matrix().T + B.mean(axis=0)
    return float(np.max(np.linalg.norm(fitted - B, axis=1)))


LAND = -math.atan2(TET[2, 2], TET[2, 1])  # the roll about 0-1 that lands joint 2


def test_the_worst_of_several_rolls_is_named_where_it_is() -> None:
    """Two rolls: the first exact (it lands joint 2), the second also stretching actuator 5
    (2-3) by 1 cm. Each roll class names the second roll, its actuator and its values, as
    computed here (lengths by hand, the rigid fit by scipy)."""
    landed = _rot_x(TET, LAND)
    stretched = landed.copy()
    stretched[3] += 0.01 * (landed[3] - landed[2]) / np.linalg.norm(landed[3] - landed[2])
    rep = _rolls([TET, landed, TET, stretched])
    r = rep["roll_lengths"]
    assert not r.ok and r.frame == 2 and r.members == (5,) and r.n_violations == 1
    assert r.worst == pytest.approx(-0.01, abs=1e-12)
    assert r.where == "actuator 5 (2-3) changes by 0.01 m, between frames 2 and 3"
    rig = rep["roll_rigid"]
    res = _fit_residual(TET, stretched)
    assert res > 1e-3 and _fit_residual(TET, landed) < 1e-12
    assert not rig.ok and rig.frame == 2 and rig.members == () and rig.n_violations == 1
    assert rig.worst == pytest.approx(-res, rel=1e-6)
    assert rig.where == f"rigid fit residual {res:.3g} m, between frames 2 and 3"
    land = rep["roll_lands"]
    assert land.ok and land.members == (2,) and land.worst == pytest.approx(0.0, abs=1e-12)
    assert land.where.startswith("vertex 2 lands (height ")


@pytest.mark.parametrize("seed", range(6))
def test_a_proper_rotation_is_rigid_and_a_mirror_image_is_not(seed: int) -> None:
    """A random rotation of the tetrahedron (QR of a Gaussian matrix, det +1) is a rigid
    roll whatever the round-off in its determinant: its residual is round-off and the text
    has no reflection; its mirror image (x -> -x) keeps every length but is flagged."""
    rng = np.random.default_rng(seed)
    Q, Rr = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(Rr))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    B = TET @ Q.T + rng.normal(size=3)
    rig = _rolls([TET, B])["roll_rigid"]
    assert rig.ok and rig.worst <= 0 and rig.worst == pytest.approx(-_fit_residual(TET, B), abs=1e-12)
    assert rig.where.startswith("rigid fit residual ") and rig.where.endswith(" m, between frames 0 and 1")
    M = B * np.array([-1.0, 1.0, 1.0])
    rep = _rolls([TET, M])
    assert rep["roll_lengths"].ok
    bad = rep["roll_rigid"]
    assert not bad.ok and bad.worst == -math.inf and bad.members == ()
    res = _fit_residual(TET, M)
    assert res > 0.05
    assert bad.where == f"rigid fit residual {res:.3g} m (a reflection, not a rotation), between frames 0 and 1"


def test_a_roll_that_lands_nothing_names_the_lowest_joint_in_the_air() -> None:
    """Half the landing roll: joints 2 and 3 were in the air and still are; the class names
    the lower of them after the roll, by its height (by hand)."""
    half = _rot_x(TET, LAND / 2)
    r = _rolls([TET, half])["roll_lands"]
    i = 2 + int(np.argmin(half[2:, 2]))
    assert not r.ok and r.members == (i,) and r.worst == pytest.approx(-half[i, 2], abs=1e-15)
    assert r.where == f"vertex {i} lands (height {half[i, 2]:.3g} m), between frames 0 and 1"


def test_a_roll_with_every_joint_already_on_the_ground_lands_nothing() -> None:
    """A flat tetrahedron (every joint at z = 0) turned about 0-1: no joint was in the air
    to land, which the class reports as a failed landing (worst -inf)."""
    flat = TET * np.array([1.0, 1.0, 0.0])
    r = _rolls([flat, _rot_x(flat, 0.2)])["roll_lands"]
    assert not r.ok and r.worst == -math.inf and r.members == () and r.n_violations == 1
    assert r.where == "every vertex was already on the ground, between frames 0 and 1"


def test_a_pivot_exactly_at_the_tolerance_is_on_the_ground() -> None:
    """The pivot joints 0 and 1 at height exactly ``atol`` (2^-20 m) in both frames, a roll
    that lands neither 2 nor 3: only a joint higher than ``atol`` counts as in the air, so
    the pivot does not pass for a landing."""
    atol = 2.0**-20
    lifted = TET + np.array([0, 0, atol])
    half = _rot_x(lifted, LAND / 2, h=atol)
    assert half[0, 2] == atol and half[1, 2] == atol  # the pivot stays exactly there
    r = _rolls([lifted, half], atol=atol)["roll_lands"]
    i = 2 + int(np.argmin(half[2:, 2]))
    assert not r.ok and r.members == (i,) and r.worst == pytest.approx(-half[i, 2], abs=1e-15)


def test_rolls_are_checked_against_the_recorded_terrain() -> None:
    """The landing roll lifted by 0.3 m onto flat ground at z = 0.3: the same verdicts and
    values as at z = 0 (the heights are taken above the terrain)."""
    landed = _rot_x(TET, LAND)
    base = _rolls([TET, landed])
    lift = np.array([0, 0, 0.3])
    up = _rolls([TET + lift, landed + lift], terrain={"type": "flat", "z0": 0.3})
    for name in ("roll_lengths", "roll_rigid", "roll_lands", "ground_between"):
        assert up[name].ok == base[name].ok, name
        assert up[name].members == base[name].members, name
        assert up[name].worst == pytest.approx(base[name].worst, abs=1e-12), name
    assert up["roll_lands"].ok and up["roll_lands"].members == (2,)


def test_each_pair_has_its_own_rate_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    """Pair 0-1 / 2-3 holds still (0.3 m apart); far from it, actuator 6-7 moves 2 m away
    from 4-5 (0.3 m to 2.3 m). Each pair's rate bound is its own motion: the still pair's
    is 0, and the moving pair's distance grows, so both are certified from the step's two
    ends (one evaluation of both rows at s = 0, one at s = 1)."""
    calls = _counting(monkeypatch)
    near = [[0, 0, 1.0], [1, 0, 1.0], [0, 0.3, 1.0], [1, 0.3, 1.0]]
    f0 = np.array([*near, [0, 10, 1.0], [1, 10, 1.0], [0, 10.3, 1.0], [1, 10.3, 1.0]])
    f1 = f0.copy()
    f1[6:, 1] += 2.0
    r = check_trajectory(traj([f0, f1], [[0, 1], [2, 3], [4, 5], [6, 7]]))["clearance_between"]
    assert r.ok and r.members == (0, 1) and r.worst == pytest.approx(0.3 - 0.05, abs=1e-12)
    assert calls == [2, 2]


def test_a_crossing_between_frames_is_described_exactly() -> None:
    """Actuator 2-3 rises through 0-1 (they touch half way): the text names both actuators
    by index and joints, and the parameter of the contact."""
    A = [[0, 0, 1.0], [1, 0, 1.0]]
    f0 = [*A, [0.5, -0.5, 0.8], [0.5, 0.5, 0.8]]
    f1 = [*A, [0.5, -0.5, 1.2], [0.5, 0.5, 1.2]]
    r = check_trajectory(traj([f0, f1], [[0, 1], [2, 3]]))["clearance_between"]
    assert r.where == "actuator 0 (0-1) and actuator 1 (2-3) at s=0.500, between frames 0 and 1"


# --- the transitions (check_between.check_between, _clearance_between) -----------------------------


def test_the_small_path_keeps_its_lower_bound_up_to_the_pair_count(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two actuators 4 m apart, one pair: with ``_ALL_PAIRS_MAX`` = 1 (the pair count) the
    all-pairs path reports its documented lower bound (a finite value, 'a lower bound; no
    pair comes close'); at 0 the large path finds no pair within reach (empty class)."""
    import larkit.check_common as common

    f0 = [[0, 0, 1.0], [1, 0, 1.0], [0, 4.0, 1.0], [1, 4.0, 1.0]]
    t = traj([f0, f0], [[0, 1], [2, 3]])
    monkeypatch.setattr(common, "_ALL_PAIRS_MAX", 1)
    small = check_trajectory(t)["clearance_between"]
    assert small.ok and math.isfinite(small.worst) and small.worst <= 4.0 - 0.05
    assert "a lower bound; no pair comes close" in small.where
    monkeypatch.setattr(common, "_ALL_PAIRS_MAX", 0)
    large = check_trajectory(t)["clearance_between"]
    assert large.ok and large.worst == math.inf and large.where == "no transition of this kind"


def test_format_1_checks_its_straight_steps_and_skips_its_rolled_frames() -> None:
    """Format 1: frame 1 is a straight step (actuator 0-1 sweeps to half its length and
    back: 0.6 m at s = 0.5, below min_length 0.8), frame 2 a rolled frame (a step and a roll
    mixed: skipped). The step is checked, the rolled transition is not, rolls are not
    checked, and the ground between frames sees only the step."""
    f0 = [[0, 0, 0.5], [1, 0.6, 0.5]]
    f1 = [[0, 0, 0.5], [-1, 0.6, 0.5]]
    f2 = [[0, 0, 0.5], [0.6, 1.0, 0.5]]  # a "rolled" frame that would shorten 0-1 on the way
    t = traj([f0, f1, f2], [[0, 1]], rolled=np.array([False, False, True]), format_version=1, min_length=0.8)
    rep = check_trajectory(t)
    r = rep["min_length_between"]
    assert not r.ok and r.frame == 0 and r.n_violations == 1 and r.worst == pytest.approx(0.6 - 0.8, abs=1e-12)
    assert r.where == "actuator 0 (0-1) at s=0.500, between frames 0 and 1"
    assert rep.notes == ["1 rolled frame(s) of a format-1 file mix a step and a roll: not checked between"]
    assert "roll_lengths" not in {c.name for c in rep.results}
    assert rep["ground_between"].where == "no transition of this kind"  # flat ground: the frames decide


def test_the_ground_between_frames_follows_the_runs_ground_flag() -> None:
    """A trajectory recorded with the ground enforced (extra ``ground`` True) is checked
    between frames on its terrain; with it off, neither ground class is reported."""
    step = {"type": "step", "height": 0.1, "position": 0.0, "ramp": 0.01}
    f0 = [[-3, 0, 0.5], [-1, 0, 0.01]]
    f1 = [[-3, 0, 0.5], [1, 0, 0.12]]
    # the flag as saved (a 1-element array), as a scalar, as one value a frame
    for flag in (np.array([True]), np.array(True), np.array([True, True])):
        on = check_trajectory(traj([f0, f1], [[0, 1]], terrain=step, max_length=10.0, extra={"ground": flag}))
        assert not on["ground_between"].ok and on["ground_between"].members == (1,)
        assert on["ground"].ok  # the frames themselves are above the step
    off = traj([f0, f1], [[0, 1]], terrain=step, max_length=10.0, extra={"ground": np.array([False])})
    assert {"ground", "ground_between"} & {c.name for c in check_trajectory(off).results} == set()


def test_the_rate_from_positions_is_described_exactly() -> None:
    """The perpendicular motion of test_check_between: 2.236 m/s at the step's end."""
    f0 = [[0, 0, 0.5], [1, 0, 0.5]]
    f1 = [[0, 0, 0.5], [1, 0.5, 0.5]]
    r = check_trajectory(traj([f0, f1], [[0, 1]], rate_limit=0.87))["rate_from_positions"]
    exact = 0.25 / math.hypot(1, 0.5) / 0.1
    assert r.where == f"actuator 0 (0-1): |dL/dt| up to {exact:.4g} m/s, between frames 0 and 1"


def test_a_value_of_exactly_zero_between_frames_is_satisfied_and_not_counted() -> None:
    """An actuator held at exactly its minimum length (1 m, min_length 1): g = 0 in every
    frame and between them, satisfied, no violation counted."""
    f = [[0, 0, 0.5], [1.0, 0, 0.5]]
    r = check_trajectory(traj([f, f], [[0, 1]], min_length=1.0))["min_length_between"]
    assert r.ok and r.worst == 0.0 and r.n_violations == 0


@pytest.mark.parametrize("large", [False, True])
def test_a_crossing_out_and_back_is_found_in_both_steps(large: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """Frames 0, 1, 0 with actuator 2-3 rising through 0-1 and back: both steps cross, on
    either path; each step is bounded by its own two frames."""
    import larkit.check_common as common

    if large:
        monkeypatch.setattr(common, "_ALL_PAIRS_MAX", 0)
    f0, f1 = _short_pair(0.6, 1.4)
    r = check_trajectory(traj([f0, f1, f0], [[0, 1], [2, 3]]))["clearance_between"]
    assert not r.ok and r.n_violations == 2 and r.frame == 0 and r.worst == pytest.approx(-0.05, abs=1e-6)


def test_long_actuators_touching_near_their_ends_between_frames() -> None:
    """Actuator 0-1 (4 m along x) and 2-3 (4 m along y, across x = 3.9) rising from 0.4 m
    below it to 0.4 m above: they touch half way, near 0-1's end, while their midpoints stay
    1.9 m apart; the bound from midpoints and half lengths must still send the pair to the
    exact refinement."""
    A = [[0, 0, 1.0], [4.0, 0, 1.0]]
    f0 = [*A, [3.9, -2.0, 0.6], [3.9, 2.0, 0.6]]
    f1 = [*A, [3.9, -2.0, 1.4], [3.9, 2.0, 1.4]]
    rep = check_trajectory(traj([f0, f1], [[0, 1], [2, 3]], max_length=9.0))
    assert rep["clearance"].ok
    r = rep["clearance_between"]
    assert not r.ok and r.members == (0, 1) and r.worst == pytest.approx(-0.05, abs=1e-6)


@pytest.mark.parametrize("batch", [400_000, 1])
def test_the_lower_bound_of_far_pairs_names_the_closest_step(batch: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """No pair comes close: the class reports the smallest documented lower bound, at the
    step and pair where it is (step 1 of 0, 1, 2: its pair comes from 5 m to 4 m; step 2
    repeats step 1 backwards, the same bound: the first is named), with the exact text."""
    import larkit.check_between as cb

    monkeypatch.setattr(cb, "_BATCH", batch)
    A = [[0, 0, 1.0], [1, 0, 1.0]]
    f0 = [*A, [-0.5, 0.5, 6.0], [-0.5, -0.5, 6.0]]
    f1 = [*A, [-0.5, 0.5, 5.0], [-0.5, -0.5, 5.0]]
    f2 = [*A, [0.5, 0.5, 5.0], [0.5, -0.5, 5.0]]
    r = check_trajectory(traj([f0, f1, f2, f1], [[0, 1], [2, 3]]))["clearance_between"]
    # step 1: lb = (|c_a - c_b| - h_a - h_b at both ends - lip) / 2 - diameter (as in test_check_strength)
    lb = 0.5 * ((math.sqrt(17.0) - 1.0) + (4.0 - 1.0) - 1.0) - 0.05
    assert r.ok and r.worst == pytest.approx(lb, abs=1e-12) and r.frame == 1 and r.members == (0, 1)
    assert r.where == (
        "actuator 0 (0-1) and actuator 1 (2-3) (a lower bound; no pair comes close), between frames 1 and 2"
    )


def test_a_pair_bounded_above_minus_atol_is_not_refined() -> None:
    """With a coarse tolerance (3 m) the far pair of the test above has a lower bound of
    2.5 m >= -atol: it is certified by the bound, which is reported, not refined to 3.95 m."""
    A = [[0, 0, 1.0], [1, 0, 1.0]]
    f1 = [*A, [-0.5, 0.5, 5.0], [-0.5, -0.5, 5.0]]
    f2 = [*A, [0.5, 0.5, 5.0], [0.5, -0.5, 5.0]]
    r = check_trajectory(traj([f1, f2], [[0, 1], [2, 3]]), 3.0)["clearance_between"]
    lb = 0.5 * ((math.sqrt(17.0) - 1.0) + (4.0 - 1.0) - 1.0) - 0.05
    assert r.ok and r.worst == pytest.approx(lb, abs=1e-12) and "a lower bound" in r.where


@pytest.mark.parametrize(("atol", "ok"), [(0.25, True), (0.125, False)])
def test_a_value_exactly_at_the_tolerance_between_frames(atol: float, ok: bool) -> None:
    """An actuator held at 0.75 m, min_length 1 m: g = -0.25 exactly, between frames too:
    satisfied at atol 0.25, violated (and counted) at 0.125."""
    f = [[0, 0, 0.5], [0.75, 0, 0.5]]
    r = check_trajectory(traj([f, f], [[0, 1]], min_length=1.0), atol)["min_length_between"]
    assert r.worst == -0.25 and r.ok == ok and r.n_violations == (0 if ok else 1)


# --- the ground between frames (check_between._ground) ---------------------------------------------

STEP = {"type": "step", "height": 0.1, "position": 0.0, "ramp": 0.01}  # Lipschitz constant 15


def _rows_after_the_ends(monkeypatch: pytest.MonkeyPatch) -> list[np.ndarray]:
    """The rows ``lipschitz_minimum`` evaluates in ``check_between``, call by call."""
    import larkit.check_between as cb

    seen: list[np.ndarray] = []
    orig = cb.lipschitz_minimum

    def spy(g, lip, atol, max_depth=cb.MAX_DEPTH):  # type: ignore[no-untyped-def]
        def recorded(r: np.ndarray, s: np.ndarray) -> np.ndarray:
            seen.append(np.asarray(r).copy())
            return g(r, s)

        return orig(recorded, lip, atol, max_depth)

    monkeypatch.setattr(cb, "lipschitz_minimum", spy)
    return seen


def test_the_ground_bound_of_a_joint_is_its_own_motion(monkeypatch: pytest.MonkeyPatch) -> None:
    """Over stepped ground (slope up to 15): joint 0 holds still 0.5 m up, joint 1 rises
    straight up by 0.2 m (its height above the ground is linear in s), joint 2 crosses the
    step's ramp 0.3 m up. Each joint's rate bound is its own motion, |dz| + Lip(h) |dxy|:
    joints 0 and 1 are decided from the step's two ends, only joint 2 is bisected; the
    certified value is at least the minimum that dense sampling finds."""
    seen = _rows_after_the_ends(monkeypatch)
    f0 = [[-2.0, 0, 0.5], [-1.0, 0, 0.5], [-1.0, 1.0, 0.4]]
    f1 = [[-2.0, 0, 0.5], [-1.0, 0, 0.7], [1.0, 1.0, 0.4]]
    rep = check_trajectory(traj([f0, f1], [[0, 1], [1, 2]], terrain=STEP, max_length=9.0))
    r = rep["ground_between"]
    later = np.concatenate(seen[2:]) if len(seen) > 2 else np.zeros(0, dtype=int)
    assert seen[0].tolist() == [0, 1, 2] and seen[1].tolist() == [0, 1, 2]  # the two ends of every joint
    assert later.size > 0 and set(later.tolist()) == {2}  # only joint 2 is bisected
    from larkit.terrain import terrain_from_spec

    ter = terrain_from_spec(json.dumps(STEP))
    s = np.linspace(0, 1, 100_001)[:, None]
    p = np.asarray(f0)[2] + s * (np.asarray(f1)[2] - np.asarray(f0)[2])
    brute = float(np.min(p[:, 2] - ter.height(p[:, :2])))
    # certified: the value is a sample, so at least the true minimum (dense sampling, to 1e-6)
    assert r.ok and r.members == (2,) and brute - 1e-6 <= r.worst <= 0.4 and brute > 0.29
