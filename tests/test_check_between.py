"""The independent checker between frames (issue 14 item 3, issue 22 item 1): planted violations.

Each case has two feasible frames and a violation only between them, with the exact answer
derived by hand; random motions are compared with dense sampling (an independent method).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from larkit.check import check_trajectory, segment_pair_distance
from larkit.check_between import lipschitz_minimum, straight_line_rates
from larkit.trajectory import Trajectory


def traj(frames, edges, *, rolled=None, rate_limit=None, min_angle=None, terrain=None, dt=0.1, **kw) -> Trajectory:
    P = np.asarray(frames, dtype=float)
    return Trajectory(
        positions=P,
        edges=np.asarray(edges),
        time=dt * np.arange(len(P)),
        min_length=kw.pop("min_length", 0.1),
        max_length=kw.pop("max_length", 5.0),
        diameter=kw.pop("diameter", 0.05),
        rate_limit=rate_limit,
        min_angle=min_angle,
        rolled=None if rolled is None else np.asarray(rolled),
        terrain=None if terrain is None else json.dumps(terrain),
        **kw,
    )


def test_two_actuators_crossing_between_frames() -> None:
    # actuator 0-1 along x at z = 1; actuator 2-3 along y passes from z = 0.8 to z = 1.2 through it
    A = [[0, 0, 1], [1, 0, 1]]
    f0 = [*A, [0.5, -0.5, 0.8], [0.5, 0.5, 0.8]]
    f1 = [*A, [0.5, -0.5, 1.2], [0.5, 0.5, 1.2]]
    rep = check_trajectory(traj([f0, f1], [[0, 1], [2, 3]]))
    assert rep["clearance"].ok  # both frames are 0.2 m apart
    bad = rep["clearance_between"]
    assert not bad.ok and bad.members == (0, 1) and bad.frame == 0
    assert bad.worst == pytest.approx(-0.05, abs=1e-6)  # they touch (distance 0) at s = 0.5
    assert "s=0.500" in bad.where
    assert not rep.ok
    # the same motion stopped short of the other actuator is fine
    f1_ok = [*A, [0.5, -0.5, 0.9], [0.5, 0.5, 0.9]]
    assert check_trajectory(traj([f0, f1_ok], [[0, 1], [2, 3]])).ok


def test_an_actuator_shortening_below_its_minimum_between_frames() -> None:
    # 0-1 goes from (1, 0.6) to (-1, 0.6): 1.166 m at both ends, 0.6 m half way
    f0 = [[0, 0, 0.5], [1, 0.6, 0.5]]
    f1 = [[0, 0, 0.5], [-1, 0.6, 0.5]]
    rep = check_trajectory(traj([f0, f1], [[0, 1]], min_length=0.8))
    assert rep["min_length"].ok
    r = rep["min_length_between"]
    assert not r.ok and r.worst == pytest.approx(0.6 - 0.8, abs=1e-12) and "s=0.500" in r.where


def test_a_joint_angle_closing_and_reopening() -> None:
    # at vertex 0: actuator to (1, 0, 0) and one swinging from (2, 0.5, 0) to (2, -0.5, 0): angle 0 half way
    base = [[0, 0, 0.3], [1, 0, 0.3]]
    f0, f1 = [*base, [2, 0.5, 0.3]], [*base, [2, -0.5, 0.3]]
    rep = check_trajectory(traj([f0, f1], [[0, 1], [0, 2]], min_angle=0.15))
    assert rep["angle"].ok  # atan(0.25) = 0.245 rad at both ends
    r = rep["angle_between"]
    assert not r.ok and r.worst == pytest.approx(-0.15, abs=1e-6) and r.members[0] == 0


def test_a_joint_dipping_below_stepped_ground_on_a_straight_line() -> None:
    ramp = 0.01
    step = {"type": "step", "height": 0.1, "position": 0.0, "ramp": ramp}
    # vertex 1 from (-1, 0.01) to (1, 0.12); the ground rises to 0.1 at x = ramp/2
    f0 = [[-3, 0, 0.5], [-1, 0, 0.01]]
    f1 = [[-3, 0, 0.5], [1, 0, 0.12]]
    rep = check_trajectory(traj([f0, f1], [[0, 1]], terrain=step, max_length=10.0))
    assert rep["ground"].ok
    r = rep["ground_between"]
    # brute force on a million points of the line (the minimum is inside the ramp's end)
    from larkit.terrain import terrain_from_spec

    s = np.linspace(0, 1, 1_000_001)
    x, z = -1 + 2 * s, 0.01 + 0.11 * s
    brute = float(np.min(z - terrain_from_spec(json.dumps(step)).height(np.stack([x, 0 * x], axis=1))))
    assert brute < -0.03
    assert not r.ok and r.members == (1,) and r.worst == pytest.approx(brute, abs=1e-6)


def _rot_x(P, h, phi):
    c, s = np.cos(phi), np.sin(phi)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return (np.asarray(P) - [0, 0, h]) @ R.T + [0, 0, h]


TET = np.array([[0, 0, 0.0], [1, 0, 0], [0.5, 0.8, 0], [0.5, 0.3, 0.8]])
TET_E = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]


def test_a_roll_that_passes_below_the_ground() -> None:
    # a rigid rotation by -60 .. +60 degrees about the horizontal axis y = 0, z = 0.5, past its lowest point
    h = 0.5
    mid = np.array([[0, -0.1, -0.2], [1, -0.1, -0.2], [0.5, 0.1, -0.2], [0.5, 0, 0.2]])  # below ground half way
    f0, f1 = _rot_x(mid, h, -np.pi / 3), _rot_x(mid, h, np.pi / 3)
    rep = check_trajectory(traj([f0, f1], TET_E, rolled=[False, True], max_length=3.0, min_length=0.1))
    assert rep["ground"].ok and rep["roll_lengths"].ok and rep["roll_rigid"].ok
    phis = np.linspace(-np.pi / 3, np.pi / 3, 200_001)
    c, s_ = np.cos(phis), np.sin(phis)
    lowest = min(float(np.min(h + c * (p[2] - h) + s_ * p[1])) for p in mid)  # z of each arc, densely
    assert lowest < -0.2
    r = rep["ground_between"]
    assert not r.ok and r.worst == pytest.approx(lowest, abs=1e-6)


def _rolled_pair(f0, f1):
    return traj([f0, f1], TET_E, rolled=[False, True], max_length=3.0)


def test_a_roll_must_keep_lengths_be_rigid_and_land_a_vertex() -> None:
    # a genuine roll about the edge 0-1 (on the ground) until vertex 2 lands... built by rotation
    lifted = TET.copy()
    lifted[2, 2] = 0.3  # vertex 2 in the air, 0-1 on the ground (the pivot)
    ax = lifted[1] - lifted[0]
    ax /= np.linalg.norm(ax)
    # angle that lands vertex 2: its height is r sin(...) about the x axis through 0-1
    phi = -np.arctan2(lifted[2, 2], lifted[2, 1])
    landed = _rot_x(lifted, 0.0, phi)
    good = check_trajectory(_rolled_pair(lifted, landed))
    for name in ("roll_lengths", "roll_rigid", "roll_lands", "ground_between"):
        assert good[name].ok, (name, good[name])
    assert landed[2, 2] == pytest.approx(0.0, abs=1e-12)
    # the same roll, but the "roll" also stretches actuator 2-3 by 1 cm: a commanded change in a roll
    stretched = landed.copy()
    stretched[3] += 0.01 * (landed[3] - landed[2]) / np.linalg.norm(landed[3] - landed[2])
    bad = check_trajectory(_rolled_pair(lifted, stretched))
    assert not bad["roll_lengths"].ok and bad["roll_lengths"].worst == pytest.approx(-0.01, abs=1e-9)
    assert bad["roll_lengths"].members == (5,) and not bad["roll_rigid"].ok
    # a mirror image keeps every length but is not a rotation
    mirror = landed * [1, -1, 1]
    assert not check_trajectory(_rolled_pair(lifted, mirror))["roll_rigid"].ok
    # a rotation that lands nothing
    half = _rot_x(lifted, 0.0, phi / 2)
    assert not check_trajectory(_rolled_pair(lifted, half))["roll_lands"].ok


def test_rate_from_positions_not_from_the_recorded_rates() -> None:
    # perpendicular motion: the rate is 0 at the start and 2.236 m/s at the end of the step
    f0 = [[0, 0, 0.5], [1, 0, 0.5]]
    f1 = [[0, 0, 0.5], [1, 0.5, 0.5]]
    t = traj([f0, f1], [[0, 1]], rate_limit=0.87, length_rates=np.zeros((2, 1)))
    rep = check_trajectory(t)
    assert rep["rate_limit"].ok  # what the QP recorded says nothing of the motion
    r = rep["rate_from_positions"]
    exact = 0.25 / np.hypot(1, 0.5) / 0.1
    assert not r.ok and r.worst == pytest.approx(0.87 - exact, rel=1e-12)
    # the same by finite differences of L(s) along the line (an independent route)
    s = np.linspace(0, 1, 200_001)
    L = np.hypot(1, 0.5 * s)
    assert np.max(np.abs(np.diff(L) / np.diff(s))) / 0.1 == pytest.approx(exact, rel=1e-4)


@pytest.mark.parametrize("seed", range(8))
def test_random_straight_lines_against_dense_sampling(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k = 40
    P0 = rng.normal(size=(k, 4, 3))
    P1 = P0 + 0.6 * rng.normal(size=(k, 4, 3))
    d = P1 - P0
    lip = np.max(np.linalg.norm(d[:, :2], axis=2), axis=1) + np.max(np.linalg.norm(d[:, 2:], axis=2), axis=1)

    def g(r, s):
        Q0, Q1 = P0[r] + s[:, None, None] * d[r], None
        del Q1
        return segment_pair_distance(Q0[:, 0], Q0[:, 1], Q0[:, 2], Q0[:, 3]) - 0.3

    value, _ = lipschitz_minimum(g, lip, atol=1e-9)
    ss = np.linspace(0, 1, 4001)
    violated = 0
    for i in range(k):
        Q = P0[i][None] + ss[:, None, None] * d[i][None]
        brute = segment_pair_distance(Q[:, 0], Q[:, 1], Q[:, 2], Q[:, 3]).min() - 0.3
        if value[i] >= -1e-9:  # certified: the true minimum, so every sample, is >= -atol
            assert brute >= -1e-9
        else:  # a violation: a point that low exists, and it is within atol of the true minimum
            assert brute - lip[i] / 4000 <= value[i] <= brute + 1e-9
            violated += 1
    assert violated >= 3  # the seeds give both kinds
    # rates: exact maximum at an end, against dense finite differences
    edges = np.array([[0, 1], [2, 3], [1, 3]])
    rate = straight_line_rates(P0, P1, edges, np.full(k, 0.1))
    s = np.linspace(0, 1, 20001)
    for i in range(5):
        dd = (P0[i, edges[:, 0]] - P0[i, edges[:, 1]])[None] + s[:, None, None] * (
            d[i, edges[:, 0]] - d[i, edges[:, 1]]
        )
        L = np.linalg.norm(dd, axis=2)
        fd = np.max(np.abs(np.diff(L, axis=0)) / np.diff(s)[:, None], axis=0) / 0.1
        np.testing.assert_allclose(rate[i], fd, rtol=2e-3)


def test_format_1_rolled_frames_are_not_checked_between_and_say_so() -> None:
    lifted = TET.copy()
    lifted[2, 2] = 0.3
    stretched = _rot_x(lifted, 0.0, -0.2) * [1, 1, 1]
    t = traj([lifted, stretched], TET_E, rolled=[False, True], max_length=3.0, format_version=1)
    rep = check_trajectory(t)
    assert any("format-1" in n for n in rep.notes)
    assert "roll_lengths" not in {r.name for r in rep.results}


def test_a_real_run_with_rolls_passes_every_check(tmp_path) -> None:
    """A short pyramid34 S with its first roll: every transition is a straight step or a roll."""
    from larkit.locomotion.controller import LocomotionOptions
    from larkit.locomotion.paths import resolve_path
    from larkit.locomotion.rundir import FILES, run_locomotion
    from larkit.robots import get_robot
    from larkit.trajectory import load_trajectory

    opts = LocomotionOptions(max_steps=75)
    s = run_locomotion(get_robot("pyramid34"), lambda c: resolve_path("s-curve", c), opts, tmp_path, figures=False)
    tr = load_trajectory(tmp_path / FILES["trajectory"])
    assert tr.format_version == 2 and s["rolls"] >= 1 and s["steps"] == 75
    assert tr.n_frames == 1 + s["steps"] + s["rolls"]
    rep = check_trajectory(tr)
    assert rep.ok, rep.format_table()
    k = int(np.flatnonzero(tr.rolled)[0])
    np.testing.assert_allclose(tr.lengths[k], tr.lengths[k - 1], atol=1e-12)  # the roll frame: lengths unchanged
    assert tr.time[k] == tr.time[k - 1] and not tr.rolled[k - 1]
    assert s["max_constraint_violation"] <= 1e-6
