"""Certification of the straight-line motion between two configurations, against dense sampling."""

from __future__ import annotations

import numpy as np
import pytest

from larkit.constraints import ConstraintKind, ConstraintOptions, evaluate_constraints
from larkit.constraints.sweep import certify_motion
from larkit.model import ActuatorLimits, Robot
from larkit.robots import get_robot
from larkit.terrain import Step

NAMES = {
    "min_length": ConstraintKind.MIN_LENGTH,
    "max_length": ConstraintKind.MAX_LENGTH,
    "clearance": ConstraintKind.CLEARANCE,
    "ground": ConstraintKind.GROUND,
    "angle": ConstraintKind.ANGLE,
}


def sampled_minima(robot, P0, P1, options=None, ts=None):
    """Smallest value of each class over samples of the motion (an upper bound of the true minimum);
    values above 0.5 are not looked at (inf when a class has none below)."""
    options = ConstraintOptions() if options is None else options
    ts = np.linspace(0, 1, 201) if ts is None else ts
    out = {name: np.inf for name in NAMES}
    for t in ts:
        mk = evaluate_constraints(robot, P0 + t * (P1 - P0), options, within=0.5).min_by_kind()
        for name, kind in NAMES.items():
            if kind in mk:
                out[name] = min(out[name], mk[kind][0])
    return out


def lifted(name: str):
    robot = get_robot(name)
    pos = robot.positions.copy()
    pos[:, 2] += 0.05 - pos[:, 2].min()
    return robot, pos


@pytest.mark.parametrize("seed", range(4))
def test_bounds_are_below_samples_and_tight(seed: int) -> None:
    robot, P0 = lifted("pyramid34")
    robot = robot.with_limits(min_angle=0.2)
    rng = np.random.default_rng(seed)
    P1 = P0 + 0.08 * rng.normal(size=P0.shape)
    cert = certify_motion(robot, P0, P1, resolution=1e-5)
    sampled = sampled_minima(robot, P0, P1)
    for name, c in cert.classes.items():
        s = sampled[name]
        assert c.lower_bound <= s + 1e-12, name
        if name in ("min_length", "max_length") and s < 0.5:  # exact
            assert c.lower_bound == pytest.approx(s, abs=2e-5), name
        elif name == "clearance" and s < 0.05:
            assert s - c.lower_bound < 2e-4, name
    feasible = all(v >= -1e-6 for v in sampled.values())
    assert cert.ok <= feasible  # certified implies every sample feasible


def test_static_motion_equals_the_constraint_values() -> None:
    robot, P0 = lifted("octet-2x2x2")
    robot = robot.with_limits(min_angle=0.3)
    cert = certify_motion(robot, P0, P0)
    mk = evaluate_constraints(robot, P0).min_by_kind()
    for name, kind in NAMES.items():
        want = mk[kind][0]
        got = cert.classes[name].lower_bound
        if name == "clearance":
            assert got == pytest.approx(min(want, 0.05), abs=1e-12)
        else:
            assert got == pytest.approx(want, abs=1e-12), name
    assert cert.ok == (min(v[0] for v in mk.values()) >= -1e-6)


def test_actuators_passing_through_each_other() -> None:
    # both end configurations are feasible; halfway actuator 1 passes through actuator 0
    P0 = np.array([[0, 0, 1], [1, 0, 1], [0.5, -0.5, 1.5], [0.5, 0.5, 1.5]], float)
    P1 = P0.copy()
    P1[2:, 2] = 0.5
    robot = Robot("cross", P0, np.array([[0, 1], [2, 3]]), ActuatorLimits(0.5, 2.0, 0.1))
    for P in (P0, P1):
        assert evaluate_constraints(robot, P).values.min() > 0
    cert = certify_motion(robot, P0, P1)
    assert not cert.ok and not cert.classes["clearance"].certified
    assert cert.classes["clearance"].members == (0, 1)
    assert cert.classes["clearance"].lower_bound < 0
    # distance is |1.5 - z| - ... : d(t) = |0.5 - t| ; violated while |0.5 - t| < 0.1, first at t = 0.4
    assert 0.39 < cert.t_safe <= 0.4 + 1e-5  # g >= -atol up to t_safe
    assert certify_motion(robot, P0, P0 + cert.t_safe * (P1 - P0)).ok
    assert any("clearance actuators 0 (0-1) and 1 (2-3)" in f for f in cert.failures)


def test_length_limit_crossed_mid_motion() -> None:
    # an actuator rotating about its midpoint while its ends move in straight lines shortens in between
    P0 = np.array([[-0.5, 0, 1], [0.5, 0, 1]], float)
    P1 = np.array([[0, 0.5, 1], [0, -0.5, 1]], float)
    robot = Robot("bar", P0, np.array([[0, 1]]), ActuatorLimits(0.9, 2.0, 0.1))
    cert = certify_motion(robot, P0, P1)
    L_mid = np.linalg.norm(0.5 * (P0[0] + P1[0]) - 0.5 * (P0[1] + P1[1]))
    assert cert.classes["min_length"].lower_bound == pytest.approx(L_mid - 0.9, abs=1e-14)
    assert cert.classes["min_length"].t == pytest.approx(0.5)
    assert not cert.ok
    # the first t with L(t) = 0.9: |(-0.5 + t/2, t/2)| * 2 = 0.9
    t = np.linspace(0, 1, 200001)
    L = 2 * np.hypot(-0.5 + t / 2, t / 2)
    assert cert.t_safe == pytest.approx(t[np.argmax(L < 0.9 - 1e-6)], abs=1e-4)


def test_step_terrain_hit_between_the_ends() -> None:
    P0 = np.array([[0, 0, 0.02], [0, 1, 0.02]], float)
    P1 = np.array([[2, 0, 0.12], [2, 1, 0.12]], float)
    robot = Robot("bar", P0, np.array([[0, 1]]), ActuatorLimits(0.5, 2.0, 0.05))
    terrain = Step(0.1, 1.0, ramp=0.02)
    opts = ConstraintOptions(terrain=terrain)
    for P in (P0, P1):
        assert evaluate_constraints(robot, P, opts).values.min() >= 0
    cert = certify_motion(robot, P0, P1, opts)
    assert not cert.ok and cert.classes["ground"].lower_bound < 0
    t = np.linspace(0, 1, 100001)
    g = 0.02 + 0.1 * t - terrain.height(np.stack([2 * t, 0 * t], axis=1))
    first = t[np.argmax(g < -1e-6)]
    assert cert.t_safe <= first + 1e-9 and cert.t_safe > first - 1e-3
    # safely above the step the whole way
    high = P1.copy()
    high[:, 2] = 0.2
    low0 = P0.copy()
    low0[:, 2] = 0.15
    ok = certify_motion(robot, low0, high, opts)
    # lowest just past the ramp, t = 1.01 / 2: z = 0.17525 over ground 0.1
    assert ok.ok and ok.classes["ground"].lower_bound == pytest.approx(0.07525, abs=1.1e-4)


def test_joint_folding_mid_motion() -> None:
    # actuator 1 sweeps across actuator 0 at their common joint
    P0 = np.array([[0, 0, 1], [1, 0, 1], [0, 1, 1]], float)
    P1 = np.array([[0, 0, 1], [1, 0, 1], [1, -0.3, 1]], float)
    robot = Robot("fold", P0, np.array([[0, 1], [0, 2]]), ActuatorLimits(0.5, 2.0, 0.05, min_angle=0.2))
    for P in (P0, P1):
        assert evaluate_constraints(robot, P).values.min() > 0
    cert = certify_motion(robot, P0, P1)
    assert not cert.ok and cert.classes["angle"].members == (0, 0, 1)
    assert certify_motion(robot, P0, P0 + 0.999 * cert.t_safe * (P1 - P0)).ok


def test_octet_random_motions_match_sampling() -> None:
    robot, P0 = lifted("octet-2x2x2")
    rng = np.random.default_rng(9)
    for _ in range(3):
        P1 = P0 + 0.15 * rng.normal(size=P0.shape)
        cert = certify_motion(robot, P0, P1)
        sampled = sampled_minima(robot, P0, P1, ts=np.linspace(0, 1, 101))
        for name, c in cert.classes.items():
            assert c.lower_bound <= sampled[name] + 1e-12
        if not cert.ok:
            assert certify_motion(robot, P0, P0 + cert.t_safe * (P1 - P0)).ok


def test_relative_to_start_accepts_restoring_motions_only() -> None:
    # two actuators overlapping by 2 cm (clearance g = -0.02) and a vertex 1 cm under the ground
    P0 = np.array([[0, 0, 1], [1, 0, 1], [0.5, -0.5, 1.08], [0.5, 0.5, 1.08], [3, 0, -0.01], [4, 0, 0.5]], float)
    robot = Robot("restore", P0, np.array([[0, 1], [2, 3], [4, 5]]), ActuatorLimits(0.5, 2.0, 0.1))
    apart = P0.copy()
    apart[2:4, 2] += 0.05  # actuator 1 moves away
    apart[4, 2] = 0.01  # the vertex comes up out of the ground
    assert not certify_motion(robot, P0, apart).ok
    cert = certify_motion(robot, P0, apart, relative_to_start=True)
    assert cert.ok, cert.failures
    closer = P0.copy()
    closer[2:4, 2] -= 0.03  # worse than at the start
    worse = certify_motion(robot, P0, closer, relative_to_start=True)
    assert not worse.ok and worse.classes["clearance"].members == (0, 1)
    assert worse.classes["ground"].certified
    deeper = P0.copy()
    deeper[4, 2] = -0.02
    assert not certify_motion(robot, P0, deeper, relative_to_start=True).classes["ground"].certified
