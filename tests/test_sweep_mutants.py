"""certify_motion's checks, reports and length class against independent computations.

Lengths: the exact minimum and the first time a length reaches the limit band (``g =
floor + atol/2``, where ``t_safe`` stops) against a dense scan of ``|d0 + t dd|`` refined
by bisection, for shortening, lengthening, slow (``|dd| < 1``) and fast motions, absolute
and relative to the start. Reports: every class is named, an empty class is certified with
an infinite bound, a violated or uncertified class reports a sample's value (the value of
the constraint at its ``t``), failure lines word for word, every input error by name.
"""

from __future__ import annotations

import numpy as np
import pytest

from larkit.constraints import ConstraintKind, ConstraintOptions, evaluate_constraints
from larkit.constraints.sweep import ClassBound, certify_motion
from larkit.errors import InputError
from larkit.model import ActuatorLimits, Robot
from larkit.robots import get_robot


def _bar(p0, p1, q0, q1, lo=0.9, hi=1.5, diameter=0.05):
    """One actuator from ``p0 -> p1`` (vertex 0) and ``q0 -> q1`` (vertex 1)."""
    P0 = np.array([p0, q0], float)
    P1 = np.array([p1, q1], float)
    return Robot("bar", P0, np.array([[0, 1]]), ActuatorLimits(lo, hi, diameter)), P0, P1


def _length(P0, P1, t):
    d = (P0[0] - P0[1])[None] + np.asarray(t)[:, None] * ((P1[0] - P1[1]) - (P0[0] - P0[1]))[None]
    return np.linalg.norm(d, axis=1)


def _first_time(f, grid: int = 20001) -> float:
    """First t in [0, 1] with f(t) <= 0 (f scalar-vectorised), by a scan refined by bisection; inf if none."""
    t = np.linspace(0.0, 1.0, grid)
    v = f(t)
    idx = np.flatnonzero(v <= 0)
    if idx.size == 0:
        return np.inf
    j = int(idx[0])
    if j == 0:
        return 0.0
    a, b = t[j - 1], t[j]
    for _ in range(80):
        m = 0.5 * (a + b)
        a, b = (a, m) if f(np.array([m]))[0] <= 0 else (m, b)
    return 0.5 * (a + b)


# -- lengths ---------------------------------------------------------------------------------

#: (start of vertex 0, end of vertex 0, start of vertex 1, end of vertex 1): an actuator
#: rotating about its middle (shortens, then lengthens back), stretching slowly (|dd| < 1),
#: shrinking slowly, and growing fast.
MOTIONS = [
    ((-0.5, 0, 1), (0, 0.5, 1), (0.5, 0, 1), (0, -0.5, 1)),
    ((0, 0, 1), (-0.2, 0.1, 1), (1.2, 0, 1), (1.3, -0.05, 1.1)),
    ((0, 0, 1), (0.2, 0.05, 1), (1.0, 0, 1), (0.9, 0, 1)),
    ((0, 0, 1), (-1.0, 0.3, 1), (1.0, 0, 1), (2.0, -0.4, 1.2)),
]


@pytest.mark.parametrize("atol", [1e-6, 1e-3])
@pytest.mark.parametrize("motion", range(len(MOTIONS)))
def test_length_classes_are_exact_and_stop_at_the_first_crossing(motion: int, atol: float) -> None:
    p0, p1, q0, q1 = MOTIONS[motion]
    robot, P0, P1 = _bar(p0, p1, q0, q1)
    lo, hi = robot.limits.min_length, robot.limits.max_length
    cert = certify_motion(robot, P0, P1, ConstraintOptions(ground=False, clearance=False), atol=atol)
    t = np.linspace(0.0, 1.0, 200001)
    L = _length(P0, P1, t)
    i = int(np.argmin(L))
    mn, mx = cert.classes["min_length"], cert.classes["max_length"]
    assert mn.name == "min_length" and mx.name == "max_length"
    # exact minimum of L - lo (convex |d0 + t dd|: the scan is within its curvature of it)
    assert mn.lower_bound <= L[i] - lo + 1e-15
    assert mn.lower_bound == pytest.approx(L[i] - lo, abs=1e-9)
    assert _length(P0, P1, [mn.t])[0] - lo == pytest.approx(mn.lower_bound, abs=1e-14)
    assert mn.t == pytest.approx(t[i], abs=1e-4)
    # the maximum of a convex function is at an end: hi - max(L0, L1), t where it is
    assert mx.lower_bound == pytest.approx(hi - max(L[0], L[-1]), abs=1e-14)
    assert mx.t == (1.0 if L[-1] > L[0] else 0.0)
    fails_lo, fails_hi = L.min() - lo < -atol, hi - L.max() < -atol
    assert mn.certified == (not fails_lo) and mx.certified == (not fails_hi)
    assert cert.ok == (not (fails_lo or fails_hi))
    # t_safe: the first t where a failing class reaches g = -atol/2
    want = np.inf
    if fails_lo:
        want = min(want, _first_time(lambda s: _length(P0, P1, s) - lo + 0.5 * atol))
    if fails_hi:
        want = min(want, _first_time(lambda s: hi - _length(P0, P1, s) + 0.5 * atol))
    assert cert.t_safe == pytest.approx(1.0 if cert.ok else want, abs=1e-9)
    if not cert.ok:  # and the shortened motion is certified
        short = P0 + 0.999 * cert.t_safe * (P1 - P0)
        assert certify_motion(robot, P0, short, ConstraintOptions(ground=False, clearance=False), atol=atol).ok


def test_every_motion_of_the_table_crosses_a_limit_or_not_as_intended() -> None:
    """The motions above exercise both limits (their crossings are what the test checks)."""
    crossed = set()
    for p0, p1, q0, q1 in MOTIONS:
        robot, P0, P1 = _bar(p0, p1, q0, q1)
        L = _length(P0, P1, np.linspace(0, 1, 2001))
        dd = (P1[0] - P1[1]) - (P0[0] - P0[1])
        crossed |= {("lo" if L.min() < 0.9 else "") + ("hi" if L.max() > 1.5 else ""), f"slow={dd @ dd < 1}"}
    assert {"lo", "hi", "slow=True", "slow=False"} <= crossed


@pytest.mark.parametrize("limit", ["min", "max"])
def test_lengths_relative_to_start_accept_a_violated_length_that_does_not_get_worse(limit: str) -> None:
    if limit == "min":  # 0.85 < lo = 0.9: lengthens to 0.88 (better), or shortens to 0.8 (worse)
        better = _bar((0, 0, 1), (-0.03, 0, 1), (0.85, 0, 1), (0.85, 0, 1))
        worse = _bar((0, 0, 1), (0.05, 0, 1), (0.85, 0, 1), (0.85, 0, 1))
        name, L0, b_far = "min_length", 0.85, 0.80
    else:  # 1.6 > hi = 1.5: shortens to 1.55, or lengthens to 1.7
        better = _bar((0, 0, 1), (0.05, 0, 1), (1.6, 0, 1), (1.6, 0, 1))
        worse = _bar((0, 0, 1), (-0.1, 0, 1), (1.6, 0, 1), (1.6, 0, 1))
        name, L0, b_far = "max_length", 1.6, 1.7
    opts = ConstraintOptions(ground=False, clearance=False)
    atol = 1e-3
    for robot, P0, P1 in (better,):
        assert not certify_motion(robot, P0, P1, opts, atol=atol).ok  # violated in absolute terms
        assert certify_motion(robot, P0, P1, opts, atol=atol).t_safe == 0.0  # from the start
        rel = certify_motion(robot, P0, P1, opts, atol=atol, relative_to_start=True)
        assert rel.ok and rel.classes[name].certified, rel.failures
    robot, P0, P1 = worse
    rel = certify_motion(robot, P0, P1, opts, atol=atol, relative_to_start=True)
    assert not rel.ok and not rel.classes[name].certified
    # it may get worse by atol/2 before t_safe: |L - L0| = atol/2, the length moving linearly
    assert rel.t_safe == pytest.approx(0.5 * atol / abs(b_far - L0), abs=1e-9)


# -- reports ---------------------------------------------------------------------------------


def test_a_class_without_constraints_is_certified_with_an_infinite_bound() -> None:
    """Two disjoint actuators have no joint angle: with min_angle > 0 the angle class is empty."""
    P0 = np.array([[0, 0, 1], [1, 0, 1], [0, 2, 1], [1, 2, 1]], float)
    robot = Robot("two", P0, np.array([[0, 1], [2, 3]]), ActuatorLimits(0.5, 2.0, 0.05, min_angle=0.3))
    cert = certify_motion(robot, P0, P0 + 0.01)
    assert cert.classes["angle"] == ClassBound("angle", np.inf, 0.0, (), True)
    assert isinstance(cert.classes["angle"].t, float) and cert.classes["angle"].certified is True
    assert cert.ok and cert.t_safe == 1.0
    assert {name: c.name for name, c in cert.classes.items()} == {n: n for n in cert.classes}


def test_a_motion_that_moves_nothing_reports_its_exact_minima_at_the_start() -> None:
    """Lengths and flat ground are exact classes: a constant g is at its minimum from t = 0 on,
    the earliest time, which these classes report (ties go to the start)."""
    robot = get_robot("octahedron")
    P0 = robot.positions + np.array([0.0, 0.0, 0.3 - robot.positions[:, 2].min()])
    cert = certify_motion(robot, P0, P0.copy())
    for name in ("min_length", "max_length", "ground"):
        assert cert.classes[name].t == 0.0, name


def _crossing(z1: float):
    """Actuator 1 moves down across actuator 0 (at z = 1) from z = 1.5 to ``z1``."""
    P0 = np.array([[0, 0, 1], [1, 0, 1], [0.5, -0.5, 1.5], [0.5, 0.5, 1.5]], float)
    P1 = P0.copy()
    P1[2:, 2] = z1
    return Robot("cross", P0, np.array([[0, 1], [2, 3]]), ActuatorLimits(0.5, 2.0, 0.1)), P0, P1


def _clearance_at(robot, P0, P1, t: float) -> float:
    cs = evaluate_constraints(robot, P0 + t * (P1 - P0), ConstraintOptions(ground=False))
    return float(cs.values[cs.of_kind(ConstraintKind.CLEARANCE)].min())


def test_a_violated_class_reports_the_violating_sample_and_a_line_per_failure() -> None:
    robot, P0, P1 = _crossing(0.5)
    cert = certify_motion(robot, P0, P1)
    c = cert.classes["clearance"]
    assert not c.certified and c.members == (0, 1)
    g = _clearance_at(robot, P0, P1, c.t)  # the sample's own value, not a bound below it
    assert c.lower_bound == pytest.approx(g, abs=1e-12) and g < -0.05
    assert cert.failures == [f"clearance actuators 0 (0-1) and 1 (2-3): violated, g = {g:.3g} near t = {c.t:.3g}"]


def _pass_by(delta: float):
    """Actuator 1 (along y) sweeps in x over actuator 0 (along x at z = 1) while coming down:
    over actuator 0's end (x = 1, t = 1/2) it is ``0.1 + delta`` above it (diameter 0.1), and
    closest just after: ``min_s sqrt(9 s^2 + (0.1 + delta - 0.8 s)^2)``, 0.117 for delta 0.02
    (feasible), 0.0966 for delta ~ 0 (violated)."""
    P0 = np.array([[0, 0, 1], [1, 0, 1], [-0.5, -0.5, 1.5], [-0.5, 0.5, 1.5]], float)
    P1 = P0.copy()
    P1[2:, 0] = 2.5
    P1[2:, 2] = 1.5 + 2 * (1.1 + delta - 1.5)
    return Robot("pass", P0, np.array([[0, 1], [2, 3]]), ActuatorLimits(0.5, 3.0, 0.1)), P0, P1


def test_an_uncertified_class_reports_its_smallest_sample_and_says_not_certified() -> None:
    """Without bisection (max_depth 0) only the two ends are sampled: neither violates, and
    the Lipschitz bound over the whole motion cannot prove the pair."""
    robot, P0, P1 = _pass_by(0.02)
    cert = certify_motion(robot, P0, P1, max_depth=0, clearance_within=1.0)
    c = cert.classes["clearance"]
    assert not c.certified and not cert.ok and c.members == (0, 1)
    samples = [_clearance_at(robot, P0, P1, t) for t in (0.0, 1.0)]
    assert 0 < min(samples) < 1.0  # no violation seen, and the pair is the class's smallest
    assert c.lower_bound == pytest.approx(min(samples), abs=1e-12)
    assert c.lower_bound == pytest.approx(_clearance_at(robot, P0, P1, c.t), abs=1e-12)
    assert cert.failures == [
        f"clearance actuators 0 (0-1) and 1 (2-3): not certified, g = {c.lower_bound:.3g} near t = {c.t:.3g}"
    ]
    assert 0.0 <= cert.t_safe < 1.0


def test_length_failure_lines_word_for_word() -> None:
    robot, P0, P1 = _bar((-0.5, 0, 1), (0, 0.5, 1), (0.5, 0, 1), (0, -0.5, 1))
    cert = certify_motion(robot, P0, P1, ConstraintOptions(ground=False, clearance=False))
    g = float(np.linalg.norm([0.5, 0.5, 0.0]) * 1.0 - 0.9)  # at t = 1/2 the ends are at (-0.25, 0.25) and (0.25, -0.25)
    assert cert.failures == [f"min_length actuator 0 (0-1): violated, g = {g:.3g} near t = 0.5"]


def test_the_default_depth_is_two_to_the_minus_24_of_the_step() -> None:
    """With atol = 0, t_safe of a violated pass is the start of the first interval left
    unproven at max_depth, so it depends on the depth: the default must be the documented 24."""
    robot, P0, P1 = _pass_by(1e-8)
    default = certify_motion(robot, P0, P1, atol=0.0)
    at24 = certify_motion(robot, P0, P1, atol=0.0, max_depth=24)
    at25 = certify_motion(robot, P0, P1, atol=0.0, max_depth=25)
    assert (default.t_safe, default.classes) == (at24.t_safe, at24.classes)
    assert at25.t_safe != at24.t_safe  # the depth shows here


# -- input errors ----------------------------------------------------------------------------


def test_positions_errors_name_the_argument() -> None:
    robot = get_robot("tetrahedron")
    P = robot.positions
    with pytest.raises(InputError, match=r"^positions0: expected shape \(n, 3\)"):
        certify_motion(robot, P[:, :2], P)
    with pytest.raises(InputError, match=r"^positions1: expected shape \(n, 3\)"):
        certify_motion(robot, P, P[:, :2])
    bad = P.copy()
    bad[1, 2] = np.nan
    with pytest.raises(InputError, match=r"^positions0\[1\]\[2\]: coordinate is not finite"):
        certify_motion(robot, bad, P)
    with pytest.raises(InputError, match=r"^positions1\[1\]\[2\]: coordinate is not finite"):
        certify_motion(robot, P, bad)
    more = np.vstack([P, P[:1] + 1.0])
    with pytest.raises(InputError, match=r"^positions0/positions1: expected 4 vertices, got 5 and 4$"):
        certify_motion(robot, more, P)
    with pytest.raises(InputError, match=r"^positions0/positions1: expected 4 vertices, got 4 and 5$"):
        certify_motion(robot, P, more)


@pytest.mark.parametrize(
    "kw", [dict(atol=-1e-12), dict(resolution=0.0), dict(clearance_within=-1e-12), dict(max_depth=-1)]
)
def test_bad_parameters_are_refused_one_at_a_time(kw: dict) -> None:
    robot = get_robot("tetrahedron")
    P = robot.positions + np.array([0, 0, 0.1])
    with pytest.raises(
        InputError, match=r"^certify_motion: atol, clearance_within must be >= 0, resolution > 0, max_depth >= 0$"
    ):
        certify_motion(robot, P, P, **kw)


def test_parameters_at_their_edge_are_accepted() -> None:
    robot = get_robot("tetrahedron")
    P = robot.positions + np.array([0, 0, 0.1])
    cert = certify_motion(robot, P, P + 0.001, atol=0.0, clearance_within=0.0, max_depth=0, resolution=1e-300)
    assert set(cert.classes) == {"min_length", "max_length", "ground", "clearance"}


def test_a_terrain_that_is_not_a_terrain_is_named() -> None:
    robot = get_robot("tetrahedron")
    P = robot.positions
    with pytest.raises(InputError, match=r"^options.terrain: expected a larkit.terrain.Terrain, got str$"):
        certify_motion(robot, P, P, ConstraintOptions(terrain="flat"))  # type: ignore[arg-type]
