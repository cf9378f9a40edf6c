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
from larkit.terrain import Slope, Step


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
        _, P0, P1 = _bar(p0, p1, q0, q1)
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


# -- ground ----------------------------------------------------------------------------------


def _verts(P0, P1, diameter=0.05):
    """Vertices joined in a chain (lengths far inside their limits)."""
    n = len(P0)
    edges = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)
    return (
        Robot("chain", np.asarray(P0, float), edges, ActuatorLimits(1e-3, 50.0, diameter)),
        np.asarray(P0, float),
        np.asarray(P1, float),
    )


GROUND_ONLY = dict(clearance=False)


@pytest.mark.parametrize("atol", [1e-6, 1e-3])
def test_flat_and_sloped_ground_are_exact_with_their_first_crossing(atol: float) -> None:
    slope = Slope((0.2, -0.1), 0.05)
    # vertex 0 rises, vertex 1 comes down through the ground, vertex 2 comes down to just above it
    P0 = np.array([[0.0, 0.0, 0.3], [1.0, 0.5, 0.4], [2.0, 0.0, 0.6]])
    P1 = np.array([[0.3, 0.1, 0.5], [1.2, 0.4, -0.1], [2.2, 0.3, 0.2]])
    P0[:, 2] += slope.height(P0[:, :2])
    P1[:, 2] += slope.height(P1[:, :2])
    robot, P0, P1 = _verts(P0, P1)
    for terrain in (None, slope):
        opts = ConstraintOptions(terrain=terrain, **GROUND_ONLY)
        h = (lambda xy: np.zeros(len(xy))) if terrain is None else terrain.height

        def g(i, t, h=h):
            p = P0[i] + np.asarray(t)[:, None] * (P1[i] - P0[i])
            return p[:, 2] - h(p[:, :2])

        t = np.linspace(0, 1, 10001)
        mins = np.array([g(i, t).min() for i in range(3)])
        cert = certify_motion(robot, P0, P1, opts, atol=atol)
        c = cert.classes["ground"]
        worst = int(np.argmin(mins))
        assert c.lower_bound == pytest.approx(mins[worst], abs=1e-12) and c.members == (worst,)
        z0, z1 = g(worst, [0.0])[0], g(worst, [1.0])[0]
        assert c.t == (0.0 if z0 < z1 else 1.0)  # where a linear g is smallest
        fails = mins < -atol
        assert c.certified == (not fails.any()) and cert.ok == (not fails.any())
        want = min((_first_time(lambda s, i=i: g(i, s) + 0.5 * atol) for i in np.flatnonzero(fails)), default=1.0)
        assert cert.t_safe == pytest.approx(want, abs=1e-9)
        assert fails.any() == (terrain is slope)  # through the slope; above the plane z = 0
        assert cert.failures == [
            f"ground vertex {i}: violated, g = {mins[i]:.3g} near t = 1" for i in np.flatnonzero(fails)
        ]
        rising = certify_motion(robot, P1, P0, opts, atol=atol)  # reversed: the same minima at t = 0
        assert rising.classes["ground"].t == 0.0
        assert rising.classes["ground"].lower_bound == pytest.approx(mins[worst], abs=1e-12)


def test_a_vertex_under_the_ground_from_the_start_stops_the_motion_at_once() -> None:
    robot, P0, P1 = _verts([[0, 0, -0.01], [1, 0, 0.5]], [[0, 0, 0.3], [1, 0, 0.5]])
    cert = certify_motion(robot, P0, P1, ConstraintOptions(**GROUND_ONLY))
    assert not cert.ok and cert.t_safe == 0.0
    assert certify_motion(robot, P0, P1, ConstraintOptions(**GROUND_ONLY), relative_to_start=True).ok


def test_the_tolerance_is_inclusive_for_the_exact_classes() -> None:
    """``g = -atol`` exactly (dyadic values, exact in binary) is satisfied, just below is not."""
    atol = 2.0**-10
    robot, P0, P1 = _verts([[0, 0, 0.5], [1, 0, 0.5]], [[0, 0, -atol], [1, 0, 0.5]])
    assert certify_motion(robot, P0, P1, ConstraintOptions(**GROUND_ONLY), atol=atol).ok
    below = P1.copy()
    below[0, 2] = np.nextafter(-atol, -1.0)
    assert not certify_motion(robot, P0, below, ConstraintOptions(**GROUND_ONLY), atol=atol).ok
    lo = 0.5
    opts = ConstraintOptions(ground=False, clearance=False)
    for L1, ok in ((lo - atol, True), (lo - atol - 2.0**-30, False)):
        robot, Q0, Q1 = _bar((0, 0, 1), (0, 0, 1), (1.0, 0, 1), (L1, 0, 1), lo=lo, hi=2.0)
        assert certify_motion(robot, Q0, Q1, opts, atol=atol).ok is ok
    hi = 2.0
    for L1, ok in ((hi + atol, True), (hi + atol + 2.0**-30, False)):
        robot, Q0, Q1 = _bar((0, 0, 1), (0, 0, 1), (1.0, 0, 1), (L1, 0, 1), lo=0.5, hi=hi)
        assert certify_motion(robot, Q0, Q1, opts, atol=atol).ok is ok


def _depth0_bound(g0, g1, lip):
    """The Lipschitz bound over the whole motion (no bisection): min(g0, g1, (g0 + g1 - l) / 2)."""
    return np.minimum(0.5 * (g0 + g1 - lip), np.minimum(g0, g1))


def test_nonlinear_ground_without_bisection_is_the_documented_lipschitz_bound() -> None:
    """l = |v_z| + Lip(h) |v_xy| per vertex: with max_depth 0 the bound is that of the whole motion."""
    terrain = Step(0.1, 1.0, ramp=0.2)
    rng = np.random.default_rng(5)
    for _ in range(4):
        P0 = np.column_stack([rng.uniform(0, 2, 4), rng.uniform(-1, 1, 4), rng.uniform(0.6, 0.9, 4)])
        V = np.column_stack([rng.normal(0, 0.3, (4, 2)), rng.normal(0, 0.05, 4)])
        robot, P0, P1 = _verts(P0, P0 + V)
        cert = certify_motion(robot, P0, P1, ConstraintOptions(terrain=terrain, **GROUND_ONLY), max_depth=0)
        z0 = P0[:, 2] - terrain.height(P0[:, :2])
        z1 = P1[:, 2] - terrain.height(P1[:, :2])
        lip = np.abs(V[:, 2]) + terrain.lipschitz * np.hypot(V[:, 0], V[:, 1])
        bound = _depth0_bound(z0, z1, lip)
        assert bound.min() > 0  # every vertex proven without bisection
        c = cert.classes["ground"]
        assert c.certified and c.lower_bound == pytest.approx(bound.min(), abs=1e-12)
        assert c.members == (int(np.argmin(bound)),)


@pytest.mark.parametrize("seed", range(3))
def test_nonlinear_ground_is_never_certified_above_dense_sampling(seed: int) -> None:
    terrain = Step(0.1, 1.0, ramp=0.05)
    rng = np.random.default_rng(seed)
    P0 = np.column_stack([rng.uniform(0, 0.9, 5), rng.uniform(-1, 1, 5), rng.uniform(0.02, 0.2, 5)])
    V = np.column_stack([rng.uniform(0.1, 1.5, 5), rng.normal(0, 0.2, 5), rng.normal(0, 0.05, 5)])
    robot, P0, P1 = _verts(P0, P0 + V)
    cert = certify_motion(robot, P0, P1, ConstraintOptions(terrain=terrain, **GROUND_ONLY))
    t = np.linspace(0, 1, 1001)
    p = P0[None] + t[:, None, None] * V[None]
    g = p[..., 2] - terrain.height(p[..., :2].reshape(-1, 2)).reshape(p.shape[:2])
    assert cert.classes["ground"].lower_bound <= g.min() + 1e-12
    assert cert.ok <= bool(g.min() >= -1e-6)
    if not cert.ok:
        first = t[np.argmax(g.min(axis=1) < -1e-6)]
        assert cert.t_safe <= first + 1e-12
        assert cert.failures and all(f.startswith("ground vertex ") for f in cert.failures)
        i = cert.classes["ground"].members[0]
        assert f"ground vertex {i}: violated, g = " in "\n".join(cert.failures)


def test_nonlinear_ground_relative_to_start() -> None:
    terrain = Step(0.1, 1.0, ramp=0.2)
    # vertex 0 starts 1 cm under the flat part and comes up; vertex 1 goes deeper
    up = _verts([[0, 0, -0.01], [0.5, 0, 0.5]], [[0.2, 0, 0.05], [0.6, 0, 0.5]])
    down = _verts([[0, 0, -0.01], [0.5, 0, 0.5]], [[0.2, 0, -0.03], [0.6, 0, 0.5]])
    opts = ConstraintOptions(terrain=terrain, **GROUND_ONLY)
    assert not certify_motion(*up, opts).ok
    assert certify_motion(*up, opts, relative_to_start=True).ok
    assert not certify_motion(*down, opts, relative_to_start=True).classes["ground"].certified


# -- clearance -------------------------------------------------------------------------------


def _displacement_radius(V: np.ndarray) -> float:
    """The documented D: largest displacement from the centre of the displacements' bounding box."""
    c = 0.5 * (V.min(axis=0) + V.max(axis=0))
    return float(np.sqrt(((V - c) ** 2).sum(axis=1)).max())


def test_candidates_are_the_pairs_within_diameter_two_d_and_the_margin() -> None:
    from larkit.constraints.broadphase import candidate_pairs

    rng = np.random.default_rng(2)
    m = 60  # random actuators: their distances spread continuously (a lattice's are a few values)
    centre = rng.uniform(0, 3, size=(m, 3)) + np.array([0, 0, 1.0])
    d = rng.normal(size=(m, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    P0 = np.concatenate([centre - 0.3 * d, centre + 0.3 * d])
    edges = np.stack([np.arange(m), np.arange(m, 2 * m)], axis=1)
    robot = Robot("sticks", P0, edges, ActuatorLimits(0.1, 2.0, 0.05))
    cw = 0.05
    for V in (np.tile([0.3, -0.2, 0.1], (len(P0), 1)), 0.02 * rng.normal(size=P0.shape)):
        cert = certify_motion(robot, P0, P0 + V, clearance_within=cw)
        D = _displacement_radius(V)
        assert (D == 0.0) == bool(np.all(V == V[0]))  # a common translation moves nothing relative
        want = candidate_pairs(P0, robot.edges, robot.limits.diameter + 2 * D + cw)
        assert cert.n_candidates == len(want) > 0
        wider = candidate_pairs(P0, robot.edges, robot.limits.diameter + 2 * D + cw + 0.02)
        assert len(wider) > len(want)  # the count tells the threshold to within 2 cm
    assert certify_motion(robot, P0, P0 + V, ConstraintOptions(clearance=False)).n_candidates == 0


def test_clearance_without_bisection_is_the_documented_lipschitz_bound() -> None:
    """l = max over the two actuators' ends |v_i - v_j|; with every pair a candidate (a large
    clearance_within) and max_depth 0 the class bound is the smallest whole-motion bound."""
    from larkit.constraints.broadphase import all_pairs

    P0 = np.array([[0, 0, 1], [1, 0, 1], [0.2, -0.5, 1.6], [0.4, 0.5, 1.7], [2.0, 0, 1.2], [2.5, 0.4, 1.0]], float)
    robot = Robot("three", P0, np.array([[0, 1], [2, 3], [4, 5]]), ActuatorLimits(0.3, 3.0, 0.05))
    rng = np.random.default_rng(11)
    for _ in range(3):
        V = 0.1 * rng.normal(size=P0.shape)
        cert = certify_motion(robot, P0, P0 + V, ConstraintOptions(ground=False), clearance_within=10.0, max_depth=0)
        pairs = all_pairs(robot.edges)
        assert cert.n_candidates == len(pairs) == 3
        bounds = []
        for a, b in pairs:
            ends = [*robot.edges[a], *robot.edges[b]]
            lip = max(np.linalg.norm(V[i] - V[j]) for i in ends[:2] for j in ends[2:])
            g0 = _pair_clearance(robot, P0, a, b)
            g1 = _pair_clearance(robot, P0 + V, a, b)
            bounds.append(_depth0_bound(np.array([g0]), np.array([g1]), np.array([lip]))[0])
        c = cert.classes["clearance"]
        assert min(bounds) > 0 and c.certified
        assert c.lower_bound == pytest.approx(min(bounds), abs=1e-12)
        assert c.members == tuple(int(v) for v in pairs[int(np.argmin(bounds))])


def _pair_clearance(robot, P, a, b) -> float:
    cs = evaluate_constraints(robot, P, ConstraintOptions(ground=False))
    rows = cs.of_kind(ConstraintKind.CLEARANCE)
    hit = [r for r in rows if tuple(cs.members[r, :2]) == (a, b)]
    return float(cs.values[hit[0]])


def test_far_pairs_name_no_actuator() -> None:
    """Actuators 3 m apart, moving 1 cm: the class minimum is the far pairs' bound, which
    names no actuator (-1, the members' mark for none) and holds from the start."""
    P0 = np.array([[0, 0, 1], [1, 0, 1], [0, 3, 1], [1, 3, 1]], float)
    robot = Robot("apart", P0, np.array([[0, 1], [2, 3]]), ActuatorLimits(0.5, 2.0, 0.05))
    cert = certify_motion(robot, P0, P0 + 0.01, ConstraintOptions(ground=False), clearance_within=0.05)
    assert cert.n_candidates == 0
    assert cert.classes["clearance"] == ClassBound("clearance", 0.05, 0.0, (-1, -1), True)


# -- joint angles ----------------------------------------------------------------------------


def _fan(P0, P1, min_angle=0.2, lo=0.3):
    """Joint 2 with actuators 0 (0-2) and 1 (1-2), and a bar 2-3 (vertex and actuator indices differ)."""
    robot = Robot(
        "fan",
        np.asarray(P0, float),
        np.array([[0, 2], [1, 2], [2, 3]]),
        ActuatorLimits(lo, 3.0, 0.05, min_angle=min_angle),
    )
    return robot, np.asarray(P0, float), np.asarray(P1, float)


def _angle(P, v, a, b) -> float:
    u, w = P[a] - P[v], P[b] - P[v]
    return float(np.arctan2(np.linalg.norm(np.cross(u, w)), u @ w))


def _min_norm_sampled(u0, du) -> float:
    t = np.linspace(0, 1, 200001)
    return float(np.linalg.norm(u0[None] + t[:, None] * du[None], axis=1).min())


def test_angles_without_bisection_are_the_documented_lipschitz_bound() -> None:
    """l = |v_u| / min|u(t)| + |v_w| / min|w(t)| per joint pair, the minima over the motion."""
    P0 = np.array([[1.0, 0.2, 1], [0.1, 1.0, 1.1], [0, 0, 1], [-0.8, -0.6, 1.0]])
    rng = np.random.default_rng(4)
    opts = ConstraintOptions(ground=False, clearance=False)
    for _ in range(4):
        V = 0.2 * rng.normal(size=P0.shape)
        robot, P0, P1 = _fan(P0, P0 + V, min_angle=0.1)
        cert = certify_motion(robot, P0, P1, opts, max_depth=0)
        from larkit.constraints.angles import incident_pairs

        bounds = []
        tri = incident_pairs(robot.edges)
        for v, ea, eb in tri:
            a = robot.edges[ea][robot.edges[ea] != v][0]
            b = robot.edges[eb][robot.edges[eb] != v][0]
            du, dw = V[a] - V[v], V[b] - V[v]
            mu = _min_norm_sampled(P0[a] - P0[v], du)
            mw = _min_norm_sampled(P0[b] - P0[v], dw)
            lip = np.linalg.norm(du) / mu + np.linalg.norm(dw) / mw
            g0, g1 = _angle(P0, v, a, b) - 0.1, _angle(P1, v, a, b) - 0.1
            bounds.append(_depth0_bound(np.array([g0]), np.array([g1]), np.array([lip]))[0])
        c = cert.classes["angle"]
        assert min(bounds) > 0 and c.certified
        assert c.lower_bound == pytest.approx(min(bounds), abs=1e-8)  # the sampled minima: 1e-10 relative
        assert c.members == tuple(int(x) for x in tri[int(np.argmin(bounds))])


def test_options_min_angle_overrides_the_robots() -> None:
    P0 = np.array([[1.0, 0.2, 1], [0.1, 1.0, 1.1], [0, 0, 1], [-0.8, -0.6, 1.0]])
    robot, P0, _ = _fan(P0, P0, min_angle=0.0)
    opts = ConstraintOptions(ground=False, clearance=False, min_angle=0.3)
    cert = certify_motion(robot, P0, P0, opts)
    smallest = min(_angle(P0, 2, 0, 1), _angle(P0, 2, 0, 3), _angle(P0, 2, 1, 3))
    assert cert.classes["angle"].lower_bound == pytest.approx(smallest - 0.3, abs=1e-12)
    assert "angle" not in certify_motion(robot, P0, P0, ConstraintOptions(ground=False, clearance=False)).classes


def test_angle_failure_lines_word_for_word_and_relative_to_start() -> None:
    # actuator 1 (1-2) folds onto actuator 0 (0-2) at joint 2
    P0 = np.array([[1.0, 0, 1], [0, 1.0, 1], [0, 0, 1], [-1.0, -1.0, 1]])
    P1 = P0.copy()
    P1[1] = [1.0, 0.05, 1]
    robot, P0, P1 = _fan(P0, P1, min_angle=0.2)
    opts = ConstraintOptions(ground=False, clearance=False)
    cert = certify_motion(robot, P0, P1, opts)
    c = cert.classes["angle"]
    assert c.members == (2, 0, 1) and not c.certified
    g = _angle(P0 + c.t * (P1 - P0), 2, 0, 1) - 0.2  # the violating sample's own value
    assert c.lower_bound == pytest.approx(g, abs=1e-12)
    assert cert.failures == [
        f"angle at vertex 2 between actuators 0 (0-2) and 1 (1-2): violated, g = {g:.3g} near t = {c.t:.3g}"
    ]
    # folded below min_angle at the start: opening is accepted relative to the start, closing is not
    folded = P1.copy()
    opening = P1.copy()
    opening[1] = [1.0, 0.1, 1]
    assert not certify_motion(robot, folded, opening, opts).ok
    assert certify_motion(robot, folded, opening, opts, relative_to_start=True).ok
    closing = P1.copy()
    closing[1] = [1.0, 0.02, 1]
    assert not certify_motion(robot, folded, closing, opts, relative_to_start=True).ok


def test_an_actuator_through_zero_length_gives_no_warning() -> None:
    """min |u(t)| = 0 (1/0 in the angle's Lipschitz constant), and a zero-length actuator that
    stays so (0/0): no warning, no crash, and the motion is refused (its min length)."""
    import warnings

    P0 = np.array([[1.0, 0, 1], [0, 1.0, 1], [0, 0, 1], [-1.0, -1.0, 1]])
    through = P0.copy()
    through[0] = [-1.0, 0, 1]  # vertex 0 passes through joint 2 at t = 1/2
    still = P0.copy()
    still[0] = P0[2]
    robot, _, _ = _fan(P0, P0)
    opts = ConstraintOptions(ground=False, clearance=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cert = certify_motion(robot, P0, through, opts)
        stuck = certify_motion(robot, still, still, opts)
    assert not cert.ok and not cert.classes["min_length"].certified
    assert not stuck.ok and not stuck.classes["min_length"].certified


def _dot(x: np.ndarray, y: np.ndarray) -> float:
    return float(np.einsum("ij,ij->i", x[None], y[None])[0])


def test_t_safe_stays_in_zero_one_when_a_length_crosses_at_an_end() -> None:
    """With atol = 0, a length starting exactly at its lower limit and shortening crosses at
    t = 0, and one ending an ulp above its upper limit crosses at t = 1 (to round-off). The
    quadratic's roots then fall just outside [0, 1] in floating point for some directions
    (found by a seeded search below); t_safe, a fraction of the motion, must not."""
    opts = ConstraintOptions(ground=False, clearance=False)
    rng = np.random.default_rng(0)
    low = high = 0
    for _ in range(400):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        P0 = np.array([[0, 0, 1.0], [0, 0, 1.0]])
        P0[0] += rng.uniform(0.8, 1.2) * u
        d0 = P0[0] - P0[1]
        lo = float(np.sqrt(_dot(d0, d0)))
        if lo * lo > _dot(d0, d0) and low < 3:  # the smaller root is computed below 0
            P1 = P0.copy()
            P1[0] -= 0.1 * d0
            robot = Robot("bar", P0, np.array([[0, 1]]), ActuatorLimits(lo, 5.0, 0.01))
            cert = certify_motion(robot, P0, P1, opts, atol=0.0)
            assert not cert.ok and 0.0 <= cert.t_safe <= 1e-12
            low += 1
        P1 = P0.copy()
        P1[0] += rng.uniform(0.05, 0.3) * u
        d1 = P1[0] - P1[1]
        hi = float(np.nextafter(np.linalg.norm(d1[None], axis=1)[0], 0.0))
        dd = d1 - d0
        a, b, c = _dot(dd, dd), _dot(d0, dd), _dot(d0, d0)
        if (-b + np.sqrt(max(b * b - a * (c - hi * hi), 0.0))) / a > 1.0 and high < 3:  # the larger root above 1
            robot = Robot("bar", P0, np.array([[0, 1]]), ActuatorLimits(0.1, hi, 0.01))
            cert = certify_motion(robot, P0, P1, opts, atol=0.0)
            assert not cert.ok and 1.0 - 1e-12 <= cert.t_safe <= 1.0
            high += 1
    assert low == high == 3  # both cases occurred
