"""Between steps (issue 22, item 1): both ends of a step feasible, the straight motion not.

Each case is a motion whose two end configurations satisfy every constraint while the
straight line between them passes through a violation. The step's certification must
cut such a motion (the step then takes another, feasible one, or a shorter one) or reject
it. Checked on three levels: the step's own certifier (``certify_segment``), the
stand-alone one (``certify_motion``) and ``next_config`` itself, driven by a tracking
objective that asks for exactly the bad motion. Feasibility along an accepted motion is
checked independently, by dense sampling with ``evaluate_constraints``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from larkit.constraints import ConstraintKind, ConstraintOptions, evaluate_constraints
from larkit.constraints.sweep import certify_motion
from larkit.model import ActuatorLimits, Robot
from larkit.objectives import Tracking
from larkit.step import StepOptions, next_config
from larkit.step.certify import certify_segment
from larkit.terrain import Step
from larkit.tolerances import TOL

DT = 0.1  # s
SAMPLES = 401  # dense samples of a motion: spacing 2.5e-3 of the step


@dataclass(frozen=True)
class Case:
    name: str
    robot: Robot
    p0: np.ndarray
    p1: np.ndarray
    constraints: ConstraintOptions
    kind: ConstraintKind  # the class violated in the middle


LOOSE = ActuatorLimits(min_length=0.05, max_length=5.0, diameter=0.02)


def crossing() -> Case:
    """Actuator (2, 3) sweeps down through actuator (0, 1): 0.3 m apart at both ends."""
    p0 = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.5, -0.5, 1.3], [0.5, 0.5, 1.3]])
    p1 = p0.copy()
    p1[2:, 2] = 0.7
    robot = Robot("crossing", p0, np.array([[0, 1], [2, 3]]), LOOSE)
    return Case("actuators crossing", robot, p0, p1, ConstraintOptions(), ConstraintKind.CLEARANCE)


def ground_dip() -> Case:
    """Both joints climb a 0.1 m step on a straight line that cuts through its edge."""
    p0 = np.array([[-0.1, 0.0, 0.05], [-0.1, 0.5, 0.05]])
    p1 = np.array([[0.1, 0.0, 0.12], [0.1, 0.5, 0.12]])
    robot = Robot("climber", p0, np.array([[0, 1]]), LOOSE)
    terrain = Step(height_m=0.1, position=0.0, ramp=0.01)
    return Case("joint below the ground", robot, p0, p1, ConstraintOptions(terrain=terrain), ConstraintKind.GROUND)


def length_dip() -> Case:
    """Joint 1 passes joint 0: 0.32 m apart at both ends, 0.1 m in the middle (min 0.2 m).

    A length along a straight motion of its two joints is convex in t, so it can leave its
    range in the middle only below the minimum; its maximum is at an end.
    """
    p0 = np.array([[0.0, 0.0, 0.5], [0.3, 0.1, 0.5]])
    p1 = np.array([[0.0, 0.0, 0.5], [-0.3, 0.1, 0.5]])
    robot = Robot("passer", p0, np.array([[0, 1]]), ActuatorLimits(min_length=0.2, max_length=5.0, diameter=0.02))
    return Case("length below its minimum mid-step", robot, p0, p1, ConstraintOptions(), ConstraintKind.MIN_LENGTH)


def angle_closing() -> Case:
    """Joint 2 swings across the direction of actuator (0, 1): the angle at joint 0 goes
    from 0.46 rad to 0 and back to 0.46 rad (minimum 0.3 rad)."""
    p0 = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [2.0, 1.0, 0.5]])
    p1 = p0.copy()
    p1[2, 1] = -1.0
    limits = ActuatorLimits(min_length=0.05, max_length=5.0, diameter=0.02, min_angle=0.3)
    robot = Robot("swing", p0, np.array([[0, 1], [0, 2]]), limits)
    return Case("joint angle closing and reopening", robot, p0, p1, ConstraintOptions(), ConstraintKind.ANGLE)


CASES = [crossing(), ground_dip(), length_dip()]
ALL_CASES = [*CASES, angle_closing()]


def sampled_minimum(case: Case, p0: np.ndarray, p1: np.ndarray) -> tuple[float, float]:
    """Smallest constraint value over dense samples of ``p0 -> p1`` and its ``t``."""
    best, where = np.inf, 0.0
    for t in np.linspace(0.0, 1.0, SAMPLES):
        cs = evaluate_constraints(case.robot, p0 + t * (p1 - p0), case.constraints)
        if len(cs) and cs.values.min() < best:
            best, where = float(cs.values.min()), float(t)
    return best, where


@pytest.mark.parametrize("case", ALL_CASES, ids=lambda c: c.name)
def test_case_is_feasible_at_both_ends_only(case: Case) -> None:
    """The premise: the ends satisfy every constraint, the middle violates the named class."""
    for p in (case.p0, case.p1):
        assert evaluate_constraints(case.robot, p, case.constraints).values.min() > 0.01
    low, t = sampled_minimum(case, case.p0, case.p1)
    assert low < -0.01 and 0.05 < t < 0.95
    cs = evaluate_constraints(case.robot, case.p0 + t * (case.p1 - case.p0), case.constraints)
    assert int(cs.kind[np.argmin(cs.values)]) == int(case.kind)


@pytest.mark.parametrize(
    "case", [c for c in ALL_CASES if c.kind is not ConstraintKind.MIN_LENGTH], ids=lambda c: c.name
)
def test_own_certifier_rejects(case: Case) -> None:
    """``certify_segment`` (the step's own) fails the motion and names a failing row near
    where the violation is (joint angles with the robot's ``min_angle``, as ``certify_step``
    passes it); the lengths of these cases are checked exactly, below."""
    cand = evaluate_constraints(case.robot, case.p0, case.constraints)
    cert = certify_segment(
        case.robot,
        case.p0,
        case.p1,
        cand,
        within=np.inf,
        terrain=case.constraints.terrain,
        ground=case.constraints.ground,
        clearance=case.constraints.clearance,
        min_angle=case.robot.limits.min_angle,
    )
    assert not cert.ok
    assert cert.minima[case.kind] < 0
    kinds = cand.kind[cert.failing]
    assert int(case.kind) in kinds.tolist()
    _, t_bad = sampled_minimum(case, case.p0, case.p1)
    t_cut = cert.worst_t[kinds == int(case.kind)]
    assert np.min(np.abs(t_cut - t_bad)) < 0.05


def test_own_certifier_length_is_exact() -> None:
    """The minimum length along the motion is computed in closed form: equal to sampling."""
    case = length_dip()
    cand = evaluate_constraints(case.robot, case.p0, case.constraints)
    cert = certify_segment(case.robot, case.p0, case.p1, cand, within=np.inf, terrain=None, ground=True, clearance=True)
    low, _ = sampled_minimum(case, case.p0, case.p1)
    assert not cert.ok
    assert cert.minima[ConstraintKind.MIN_LENGTH] == pytest.approx(low, abs=1e-6)


@pytest.mark.parametrize("case", ALL_CASES, ids=lambda c: c.name)
def test_sweep_certifier_rejects(case: Case) -> None:
    """``certify_motion`` fails the motion, its bound is below zero, and its certified
    prefix ``[0, t_safe]`` is feasible by dense sampling (to its ``atol``)."""
    res = certify_motion(case.robot, case.p0, case.p1, case.constraints)
    assert not res.ok
    name = {ConstraintKind.CLEARANCE: "clearance", ConstraintKind.GROUND: "ground"}.get(case.kind)
    name = name or {ConstraintKind.MIN_LENGTH: "min_length", ConstraintKind.ANGLE: "angle"}[case.kind]
    assert res.classes[name].lower_bound < 0 and not res.classes[name].certified
    assert 0.0 < res.t_safe < 1.0
    prefix = case.p0 + res.t_safe * (case.p1 - case.p0)
    assert sampled_minimum(case, case.p0, prefix)[0] >= -TOL.feasibility_atol


@pytest.mark.parametrize(
    ("case", "mode"), [(c, m) for c in ALL_CASES for m in ("own", "sweep")], ids=lambda v: getattr(v, "name", v)
)
def test_step_cuts_or_rejects(case: Case, mode: str) -> None:
    """``next_config`` asked for exactly the bad motion (a tracking objective, no other
    task) must not take it: either the step is infeasible, or the motion it returns is
    feasible all along (dense samples) and differs from the one asked for."""
    x_star = (case.p1 - case.p0).reshape(-1) / DT
    res = next_config(
        case.robot, case.p0, Tracking(x_star), DT, constraints=case.constraints, options=StepOptions(certify=mode)
    )
    if not res.ok:
        return
    assert not np.allclose(res.x_dot * res.dt, x_star * DT, atol=1e-6)
    low, t = sampled_minimum(case, case.p0, res.positions)
    assert low >= -1e-9, (low, t)


@pytest.mark.parametrize("case", ALL_CASES, ids=lambda c: c.name)
def test_without_certification_the_step_takes_the_bad_motion(case: Case) -> None:
    """The control: with ``certify="off"`` the step accepts the asked motion, so what stops
    it above is the certification and not the end-point checks."""
    x_star = (case.p1 - case.p0).reshape(-1) / DT
    res = next_config(
        case.robot, case.p0, Tracking(x_star), DT, constraints=case.constraints, options=StepOptions(certify="off")
    )
    assert res.ok and np.allclose(res.positions, case.p1, atol=1e-9)
