"""The step's own certifier for joint angles and obstacles, and the end-of-step rate check
(issue 22: mutants of ``_angle``, ``_certify_angles``, the obstacle branch of
``certify_segment`` and ``end_rate_excess`` in ``step/certify.py``).

Every property is checked against an independent method: joint angles by ``arccos`` of
the normalised dot product on dense samples of the straight motion, obstacle values by
``evaluate_constraints`` on dense samples, end rates by finite differences of the length
along the line.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from larkit.constraints import ConstraintKind, ConstraintOptions, evaluate_constraints
from larkit.constraints.obstacles import Box, Cylinder
from larkit.constraints.sweep import certify_motion
from larkit.model import ActuatorLimits, Robot
from larkit.objectives import Tracking
from larkit.step import StepOptions, next_config
from larkit.step.certify import _angle, certify_segment, certify_step, end_rate_excess, sweep_certifier
from larkit.step.cuts import Candidates, Cuts

MIN_ANGLE = 0.3  # rad
SAMPLES = 401
DT = 0.1  # s
NO_GROUND = ConstraintOptions(ground=False, clearance=False)


def fan() -> Robot:
    """Joint 0 with three actuators stored in both orientations ((0, 1), (2, 0), (3, 0)) and
    actuator (1, 2): joint angles at joints 0, 1 and 2, each actuator seen from either end."""
    p = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [0.3, 1.0, 0.5], [0.2, 0.3, 1.3]])
    e = np.array([[0, 1], [2, 0], [3, 0], [1, 2]])
    return Robot("fan", p, e, ActuatorLimits(min_length=0.05, max_length=5.0, diameter=0.02, min_angle=MIN_ANGLE))


def angle_rows_sampled(robot: Robot, cand, p0, p1, samples: int = SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """Per ANGLE row of ``cand``: (sampled ``angle - MIN_ANGLE`` over ``t`` (samples, k), t)."""
    rows = cand.of_kind(ConstraintKind.ANGLE)
    t = np.linspace(0.0, 1.0, samples)
    P = p0[None] + t[:, None, None] * (p1 - p0)[None]
    e = robot.edges
    out = np.empty((samples, rows.size))
    for c, i in enumerate(rows):
        v, ka, kb = (int(m) for m in cand.members[i])
        oa = e[ka, 1] if e[ka, 0] == v else e[ka, 0]
        ob = e[kb, 1] if e[kb, 0] == v else e[kb, 0]
        u, w = P[:, oa] - P[:, v], P[:, ob] - P[:, v]
        cos = np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
        out[:, c] = np.arccos(np.clip(cos, -1.0, 1.0)) - MIN_ANGLE
    return out, t


def test_angle_is_the_arccos_angle_and_accurate_near_0_and_pi() -> None:
    """``_angle`` equals ``arccos`` of the normalised dot product on random pairs, is 0 for
    parallel and pi for opposite vectors, and resolves 1e-9 rad where ``arccos`` cannot."""
    rng = np.random.default_rng(0)
    u, w = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    cos = np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
    np.testing.assert_allclose(_angle(u, w), np.arccos(cos), rtol=0, atol=1e-12)
    assert _angle(u[:3], 2.0 * u[:3]).tolist() == [0.0] * 3
    np.testing.assert_allclose(_angle(u[:3], -u[:3]), np.pi, rtol=0, atol=1e-15)
    x = np.array([[1.0, 0.0, 0.0]])
    assert _angle(x, np.array([[1.0, 1e-9, 0.0]]))[0] == pytest.approx(1e-9, rel=1e-9)
    assert _angle(x, np.array([[-1.0, 1e-9, 0.0]]))[0] == pytest.approx(np.pi - 1e-9, rel=1e-15)


@pytest.mark.parametrize("seed", range(6))
def test_angles_on_random_motions_against_sampling(seed: int) -> None:
    """Random motions of the fan: the certified angle minimum is at or below the sampled
    one (and, when a row fails, within the bisection's resolution of it); every row that
    sampling finds violated is failing, each failing row is near a violation, and its cut
    ``worst_t`` is where it is smallest; a certified motion keeps every angle."""
    rng = np.random.default_rng(seed)
    robot = fan()
    p0 = robot.positions
    p1 = p0 + rng.normal(scale=0.4, size=p0.shape)
    cand = evaluate_constraints(robot, p0, NO_GROUND)
    assert cand.of_kind(ConstraintKind.ANGLE).size == 5  # 3 at joint 0, 1 at joints 1 and 2
    cert = certify_segment(
        robot, p0, p1, cand, within=np.inf, terrain=None, ground=False, clearance=False, min_angle=MIN_ANGLE
    )
    g, _ = angle_rows_sampled(robot, cand, p0, p1)
    low = float(g.min())
    assert cert.minima[ConstraintKind.ANGLE] <= low + 1e-12
    rows = cand.of_kind(ConstraintKind.ANGLE)
    failing = set(cert.failing.tolist()) & set(rows.tolist())
    violated = {int(rows[c]) for c in range(rows.size) if g[:, c].min() < -1e-9}
    assert violated <= failing
    for c in range(rows.size):
        if int(rows[c]) in failing:
            assert g[:, c].min() < 1e-2
    length_ok = cert.minima[ConstraintKind.MIN_LENGTH] >= 0 and cert.minima[ConstraintKind.MAX_LENGTH] >= 0
    assert cert.ok == (not failing and length_ok)
    if failing:
        assert cert.minima[ConstraintKind.ANGLE] >= low - 2e-3
    for i, tw in zip(cert.failing, cert.worst_t, strict=True):
        if int(i) in failing:
            c = int(np.flatnonzero(rows == i)[0])
            at = angle_rows_sampled(robot, cand, p0 + tw * (p1 - p0), p0 + tw * (p1 - p0), samples=1)[0][0, c]
            assert at <= g[:, c].min() + 2e-3


def test_seeded_angle_motions_fail_and_pass() -> None:
    """The premise of the test above: some seeds close an angle, some keep them all."""
    robot = fan()
    verdicts = []
    for seed in range(6):
        p1 = robot.positions + np.random.default_rng(seed).normal(scale=0.4, size=robot.positions.shape)
        cand = evaluate_constraints(robot, robot.positions, NO_GROUND)
        cert = certify_segment(
            robot, robot.positions, p1, cand, within=np.inf, terrain=None, ground=False, clearance=False,
            min_angle=MIN_ANGLE,
        )  # fmt: skip
        verdicts.append(bool(set(cert.failing.tolist()) & set(cand.of_kind(ConstraintKind.ANGLE).tolist())))
    assert any(verdicts) and not all(verdicts)


def opening_vee(phi: float) -> tuple[Robot, np.ndarray, np.ndarray]:
    """Joint 0 with actuators to joints 1 and 2 (1 m), 0.45 rad apart; each end moves on a
    straight line that turns its actuator by ``phi`` towards the other: the angle closes by
    about ``2 phi`` (both actuators turn), while each actuator alone turns by ``<= phi``."""
    a0, da = 0.45, phi
    ang0 = np.array([0.0, a0])
    ang1 = np.array([da, a0 - da])
    p0 = np.array([[0.0, 0.0, 0.5], *[[np.cos(a), np.sin(a), 0.5] for a in ang0]])
    p1 = np.array([[0.0, 0.0, 0.5], *[[np.cos(a), np.sin(a), 0.5] for a in ang1]])
    robot = Robot("vee", p0, np.array([[0, 1], [0, 2]]), ActuatorLimits(0.05, 5.0, 0.02, min_angle=MIN_ANGLE))
    return robot, p0, p1


def test_angle_window_counts_both_actuators_turning() -> None:
    """Rows outside the window (0.15 rad above the minimum, window 0.12 rad) are certified
    only by the motion bound. Both actuators turning 0.1 rad towards each other close the
    angle by 0.2 rad, through the minimum: the motion must not be certified (uncovered),
    though each actuator alone turns less than the window. Turning 0.02 rad each (the
    bound 2 x 0.02 well inside the window) is certified."""
    within = 0.12
    robot, p0, p1 = opening_vee(0.1)
    cand = evaluate_constraints(robot, p0, NO_GROUND, within=within)
    assert cand.of_kind(ConstraintKind.ANGLE).size == 0
    g, _ = angle_rows_sampled(robot, evaluate_constraints(robot, p0, NO_GROUND), p0, p1)
    assert g[0, 0] == pytest.approx(0.15) and g.min() < -0.04  # the premise
    kw = {"within": within, "terrain": None, "ground": False, "clearance": False, "min_angle": MIN_ANGLE}
    cert = certify_segment(robot, p0, p1, cand, **kw)
    assert cert.uncovered and not cert.ok
    assert cert.minima[ConstraintKind.ANGLE] <= g.min()
    robot, p0, q1 = opening_vee(0.02)
    small = certify_segment(robot, p0, q1, cand, **kw)
    assert small.ok and not small.uncovered
    g, _ = angle_rows_sampled(robot, evaluate_constraints(robot, p0, NO_GROUND), p0, q1)
    assert 0.0 < small.minima[ConstraintKind.ANGLE] <= g.min()
    # The window's bound is the documented one, 2 max |du| / min |u|: here each actuator's
    # end moves on a chord 2 sin(phi / 2) long, nearest the joint (cos(phi / 2)) half way.
    turn = 2.0 * np.sin(0.01) / np.cos(0.01)
    assert small.minima[ConstraintKind.ANGLE] == pytest.approx(within - 2.0 * turn, rel=1e-9)


def test_angle_off() -> None:
    """``min_angle = 0``: angles are not certified (no ANGLE minimum), the closing motion
    passes; with the limit on, the same motion fails on its candidate rows (covered)."""
    robot, p0, p1 = opening_vee(0.3)
    cand = evaluate_constraints(robot, p0, NO_GROUND)
    off = certify_segment(robot, p0, p1, cand, within=np.inf, terrain=None, ground=False, clearance=False)
    assert off.ok and ConstraintKind.ANGLE not in off.minima
    on = certify_segment(
        robot, p0, p1, cand, within=np.inf, terrain=None, ground=False, clearance=False, min_angle=MIN_ANGLE
    )
    assert not on.ok and not on.uncovered


def test_angle_bound_uses_each_actuators_relative_motion() -> None:
    """Joint 0 moves up while joints 1 and 2 move down by as much: seen from joint 0, the
    two ends sweep across the line through them, so the angle goes from 0.219 rad to 0
    half way and back (minimum 0.15 rad). Each end moves, but the actuators' relative
    motion ``dp_0 - dp_i`` is what turns them: the motion must not be certified."""
    p0 = np.array([[0.0, -0.5, 0.5], [1.0, 0.0, 0.5], [2.0, 0.0, 0.5]])
    p1 = p0 + np.array([[0.0, 0.5, 0.0], [0.0, -0.5, 0.0], [0.0, -0.5, 0.0]])
    robot = Robot("sweep", p0, np.array([[0, 1], [0, 2]]), ActuatorLimits(0.05, 5.0, 0.02, min_angle=0.15))
    cand = evaluate_constraints(robot, p0, NO_GROUND)
    t = np.linspace(0.0, 1.0, SAMPLES)
    P = p0[None] + t[:, None, None] * (p1 - p0)[None]
    u, w = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    ang = np.arccos(np.clip(np.einsum("ij,ij->i", u, w) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1), -1, 1))
    assert ang[0] > 0.2 and ang[-1] > 0.2 and ang.min() < 1e-3  # the premise
    cert = certify_segment(
        robot, p0, p1, cand, within=np.inf, terrain=None, ground=False, clearance=False, min_angle=0.15
    )
    assert not cert.ok and cert.failing.tolist() == cand.of_kind(ConstraintKind.ANGLE).tolist()
    assert abs(float(cert.worst_t[0]) - 0.5) < 0.01


def test_an_actuator_through_zero_length_is_not_certified_without_a_warning() -> None:
    """Joint 1 passes through joint 0 (actuator (0, 1) has no direction half way): the
    angle there is undefined, its turn rate unbounded; the angle rows of that actuator
    fail, and the certifier neither crashes nor warns (a zero length is a case, not an
    error)."""
    p0 = np.array([[0.0, 0.0, 0.5], [0.5, 0.0, 0.5], [0.0, 1.0, 0.5]])
    p1 = p0.copy()
    p1[1, 0] = -0.5
    lim = ActuatorLimits(min_length=0.0, max_length=5.0, diameter=0.02, min_angle=MIN_ANGLE)
    robot = Robot("through", p0, np.array([[0, 1], [0, 2]]), lim)
    cand = evaluate_constraints(robot, p0, NO_GROUND)
    for within in (np.inf, 0.5):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            cert = certify_segment(
                robot, p0, p1, cand, within=within, terrain=None, ground=False, clearance=False, min_angle=MIN_ANGLE
            )
        assert not cert.ok
        assert set(cand.of_kind(ConstraintKind.ANGLE).tolist()) <= set(cert.failing.tolist())


def test_angle_tolerance_and_window_are_inclusive() -> None:
    """A right angle held still exactly ``atol`` below its minimum (``min_angle = pi/2 +
    atol`` with ``atol = 2**-30``: exact in binary) is satisfied, ``2 atol`` below is not.
    A window used up exactly (within 1 rad, one actuator turning by at most 0.5 rad: the
    bound 2 x 0.5, exact) is covered: rows outside it had ``g >= 1`` and keep ``g >= 0``."""
    atol = 2.0**-30
    p0 = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [0.0, 0.0, 1.5]])
    e = np.array([[0, 1], [0, 2]])
    assert _angle(p0[1:2] - p0[:1], p0[2:3] - p0[:1])[0] == np.pi / 2
    for below, ok in ((atol, True), (2 * atol, False)):
        robot = Robot("right", p0, e, ActuatorLimits(0.05, 5.0, 0.02, min_angle=np.pi / 2 + below))
        cand = evaluate_constraints(robot, p0, NO_GROUND)
        kw = {"terrain": None, "ground": False, "clearance": False, "atol": atol}
        cert = certify_segment(robot, p0, p0, cand, within=np.inf, min_angle=np.pi / 2 + below, **kw)
        assert cert.minima[ConstraintKind.ANGLE] == -below  # the premise: exact
        assert cert.ok is ok and (cert.failing.size == 0) is ok
    robot = Robot("right", p0, e, ActuatorLimits(0.05, 5.0, 0.02, min_angle=0.3))
    cand = evaluate_constraints(robot, p0, NO_GROUND, within=1.0)
    assert cand.of_kind(ConstraintKind.ANGLE).size == 0
    p1 = p0.copy()
    p1[1, 1] = 0.5  # actuator (0, 1): |b| = 0.5, nearest the joint (1 m) at the start
    cert = certify_segment(robot, p0, p1, cand, within=1.0, terrain=None, ground=False, clearance=False, min_angle=0.3)
    assert cert.minima[ConstraintKind.ANGLE] == 0.0
    assert cert.ok and not cert.uncovered


def _step_inputs(robot: Robot, p0: np.ndarray, p1: np.ndarray, opts: ConstraintOptions, W: float = np.inf):
    cand = Candidates(robot, p0, opts, activation=0.01, margin=1e-3, timings={"constraints": 0.0})
    cand.evaluate(W)
    return cand, Cuts(3 * p0.shape[0]), (p1 - p0).reshape(-1) / DT


def test_certify_step_cuts_a_closing_angle_where_it_closes() -> None:
    """The step's own certifier on an angle closing mid-step: not ok, one cut per failing
    angle row, each the row's linearisation at the point ``y`` of the motion where it is
    smallest (checked against ``evaluate_constraints`` at ``y``), asked at that fraction.
    ``ConstraintOptions.min_angle`` overrides the robot's: 0 certifies the same motion."""
    robot, p0, p1 = opening_vee(0.3)  # closes 0.45 -> about -0.15 rad: through 0 and 0.3
    opts = ConstraintOptions(ground=False, clearance=False)
    cand, cuts, x_dot = _step_inputs(robot, p0, p1, opts)
    v = certify_step(robot, p0, x_dot, DT, cand, cuts, opts, None, None, [])
    assert not v.ok and v.failure == "motion between steps not certified"
    assert cuts.count >= 1 and all(lab.startswith("angle") for lab in cuts.labels), cuts.labels
    g, t = angle_rows_sampled(robot, evaluate_constraints(robot, p0, opts), p0, p1)
    for J, c, tfac, lab in zip(cuts.J, cuts.c, cuts.tfac, cuts.labels, strict=True):
        tf = float(tfac[0])
        assert abs(tf - t[np.argmin(g[:, 0])]) < 0.02
        y = p0 + tf * DT * x_dot.reshape(-1, 3)
        at_y = evaluate_constraints(robot, y, opts)
        i = next(k for k in range(len(at_y)) if at_y.describe(k) == lab)
        np.testing.assert_allclose(c, -at_y.values[i] + at_y.jacobian[i] @ y.reshape(-1), atol=1e-12)
        np.testing.assert_allclose(J.toarray(), at_y.jacobian[i].toarray(), atol=1e-12)
    off = ConstraintOptions(ground=False, clearance=False, min_angle=0.0)
    cand, cuts, x_dot = _step_inputs(robot, p0, p1, off)
    assert certify_step(robot, p0, x_dot, DT, cand, cuts, off, None, None, []).ok and cuts.count == 0
    # And the reverse: a robot without an angle limit, the options asking for one.
    free = Robot("vee0", p0, robot.edges, ActuatorLimits(0.05, 5.0, 0.02))
    on = ConstraintOptions(ground=False, clearance=False, min_angle=MIN_ANGLE)
    cand, cuts, x_dot = _step_inputs(free, p0, p1, on)
    assert not certify_step(free, p0, x_dot, DT, cand, cuts, on, None, None, []).ok and cuts.count >= 1


def test_certify_step_cuts_every_failing_row() -> None:
    """Two joints whose angles both close mid-step, and a length that falls below its
    minimum: one cut for every failing row (the angle rows re-evaluated at their own
    point, the others by ``evaluate_subset``), each labelled with its row."""
    _, p0, p1 = opening_vee(0.3)
    shift = np.array([0.0, 3.0, 0.0])
    q0, q1 = np.vstack([p0, p0 + shift]), np.vstack([p1, p1 + shift])
    q1[5] = q1[3] + 0.5 * (q1[5] - q1[3]) / np.linalg.norm(q1[5] - q1[3]) * 0.03  # (3, 5) ends 1.5 cm long
    lim = ActuatorLimits(min_length=0.05, max_length=5.0, diameter=0.02, min_angle=MIN_ANGLE)
    two = Robot("two vees", q0, np.array([[0, 1], [0, 2], [3, 4], [3, 5]]), lim)
    opts = ConstraintOptions(ground=False, clearance=False)
    cand, cuts, x_dot = _step_inputs(two, q0, q1, opts)
    cert = certify_segment(
        two, q0, q1, cand.cs, within=np.inf, terrain=None, ground=False, clearance=False, min_angle=MIN_ANGLE
    )
    kinds = sorted(int(cand.cs.kind[i]) for i in cert.failing)
    assert kinds == [int(ConstraintKind.MIN_LENGTH), int(ConstraintKind.ANGLE), int(ConstraintKind.ANGLE)]
    v = certify_step(two, q0, x_dot, DT, cand, cuts, opts, None, None, [])
    assert not v.ok and cuts.count == 3
    assert sorted(cuts.labels) == sorted(cand.cs.describe(int(i)) for i in cert.failing)
    for J, c, tfac, lab in zip(cuts.J, cuts.c, cuts.tfac, cuts.labels, strict=True):  # each its own row's
        y = q0 + float(tfac[0]) * DT * x_dot.reshape(-1, 3)
        at_y = evaluate_constraints(two, y, opts)
        i = next(k for k in range(len(at_y)) if at_y.describe(k) == lab)
        np.testing.assert_allclose(c, -at_y.values[i] + at_y.jacobian[i] @ y.reshape(-1), atol=1e-12)
        np.testing.assert_allclose(J.toarray(), at_y.jacobian[i].toarray(), atol=1e-12)


# --- obstacles ---------------------------------------------------------------------------

OBSTACLES = (
    Box(center=(0.5, 0.0, 0.5), size=(0.2, 0.2, 0.2)),
    Cylinder(center=(2.0, 0.0), radius=0.1, z_lo=0.0, z_hi=1.0),
)


def bar_over(x: float, z: float) -> np.ndarray:
    return np.array([[x - 0.3, 0.0, z], [x + 0.3, 0.0, z]])


@pytest.mark.parametrize(
    ("name", "p0", "p1", "ok"),
    [
        ("box: sweeps down through it", bar_over(0.5, 0.9), bar_over(0.5, 0.1), False),
        ("box: stops above it", bar_over(0.5, 0.9), bar_over(0.5, 0.7), True),
        ("cylinder: passes through it sideways", bar_over(1.5, 0.5), bar_over(2.5, 0.5), False),
        ("cylinder: passes above it", bar_over(1.5, 1.2), bar_over(2.5, 1.2), True),
    ],
    ids=lambda v: v if isinstance(v, str) else "",
)
def test_obstacles_against_sampling(name: str, p0: np.ndarray, p1: np.ndarray, ok: bool) -> None:
    """An actuator moving past a box or a cylinder: the certified obstacle minimum is at or
    below the sampled one (within the bisection's resolution when it fails), the motion is
    certified exactly when it keeps clear, and a failing row is the obstacle it hits, cut
    where it is deepest. Passing the end values (``values1``) gives the same certificate."""
    robot = Robot("bar", p0, np.array([[0, 1]]), ActuatorLimits(0.05, 5.0, diameter=0.04))
    opts = ConstraintOptions(ground=False, clearance=False, obstacles=OBSTACLES)
    cand = evaluate_constraints(robot, p0, opts)
    rows = cand.of_kind(ConstraintKind.OBSTACLE)
    assert rows.size == 2
    ts = np.linspace(0.0, 1.0, 101)  # a cylinder's distance costs ~10 ms: fewer samples
    g = np.array([evaluate_constraints(robot, p0 + t * (p1 - p0), opts).values[rows] for t in ts])
    assert (g.min() < -0.05) is not ok  # the premise
    kw = {"within": np.inf, "terrain": None, "ground": False, "clearance": False, "obstacles": OBSTACLES}
    cert = certify_segment(robot, p0, p1, cand, **kw)
    assert cert.ok is ok and not cert.uncovered
    assert cert.minima[ConstraintKind.OBSTACLE] <= g.min() + 1e-12
    if not ok:
        hit = int(np.argmin(g.min(axis=0)))
        assert cert.failing.tolist() == [int(rows[hit])]
        assert cert.minima[ConstraintKind.OBSTACLE] >= g.min() - 2e-3
        tw = float(cert.worst_t[0])  # deepest: the obstacle's value there is its sampled minimum
        at = evaluate_constraints(robot, p0 + tw * (p1 - p0), opts).values[rows[hit]]
        assert at <= g[:, hit].min() + 2e-3
    g1 = evaluate_constraints(robot, p1, opts).values
    again = certify_segment(robot, p0, p1, cand, **kw, values1=g1)
    assert again.ok == cert.ok and again.failing.tolist() == cert.failing.tolist()
    assert again.minima == pytest.approx(cert.minima)


def test_obstacle_outside_the_window_is_uncovered() -> None:
    """The bar starts 0.3 m above the box, outside a 0.1 m window, and sweeps through it:
    only the motion bound (the fastest joint) speaks for it, and it must refuse; a 5 cm
    motion is covered."""
    p0 = bar_over(0.5, 0.9)
    robot = Robot("bar", p0, np.array([[0, 1]]), ActuatorLimits(0.05, 5.0, diameter=0.04))
    opts = ConstraintOptions(ground=False, clearance=False, obstacles=OBSTACLES)
    cand = evaluate_constraints(robot, p0, opts, within=0.1)
    assert cand.of_kind(ConstraintKind.OBSTACLE).size == 0
    kw = {"within": 0.1, "terrain": None, "ground": False, "clearance": False, "obstacles": OBSTACLES}
    cert = certify_segment(robot, p0, bar_over(0.5, 0.1), cand, **kw)
    assert cert.uncovered and not cert.ok
    small = certify_segment(robot, p0, bar_over(0.5, 0.85), cand, **kw)
    assert small.ok and not small.uncovered


@pytest.mark.parametrize("mode", ["own", "sweep", "auto"])
def test_a_step_through_an_obstacle_is_cut_in_every_certify_mode(mode: str) -> None:
    """The bar sweeps down through the box, both ends clear of it. ``certify_motion`` has no
    obstacle class (it passes the motion), so the sweep modes must still certify the
    obstacle: ``certify_step`` refuses with a cut on the obstacle row, the row's
    linearisation where the bar is deepest; and ``next_config`` asked for exactly this
    motion does not take it (it takes none, or one that keeps clear by sampling)."""
    box = OBSTACLES[:1]
    p0, p1 = bar_over(0.5, 0.9), bar_over(0.5, 0.1)
    robot = Robot("bar", p0, np.array([[0, 1]]), ActuatorLimits(0.05, 5.0, diameter=0.04))
    opts = ConstraintOptions(ground=False, clearance=False, obstacles=box)
    for p in (p0, p1):
        assert evaluate_constraints(robot, p, opts).values.min() > 0.1
    assert certify_motion(robot, p0, p1, opts).ok  # the gap the step must not inherit
    cand, cuts, x_dot = _step_inputs(robot, p0, p1, opts)
    certifier = None if mode == "own" else sweep_certifier(mode)
    v = certify_step(robot, p0, x_dot, DT, cand, cuts, opts, certifier, None, [])
    assert not v.ok and cuts.count == 1 and cuts.labels[0].startswith("obstacle 0")
    y = p0 + float(cuts.tfac[0][0]) * DT * x_dot.reshape(-1, 3)
    at_y = evaluate_constraints(robot, y, opts)
    i = next(k for k in range(len(at_y)) if at_y.describe(k) == cuts.labels[0])
    assert at_y.values[i] < 0  # cut inside the box
    np.testing.assert_allclose(cuts.c[0], -at_y.values[i] + at_y.jacobian[i] @ y.reshape(-1), atol=1e-12)
    np.testing.assert_allclose(cuts.J[0].toarray(), at_y.jacobian[i].toarray(), atol=1e-12)
    res = next_config(robot, p0, Tracking(x_dot), DT, constraints=opts, options=StepOptions(certify=mode))
    if res.ok:
        assert not np.allclose(res.positions, p1, atol=1e-6)
        for t in np.linspace(0.0, 1.0, 101):
            assert evaluate_constraints(robot, p0 + t * (res.positions - p0), opts).values.min() >= -1e-9


def test_obstacle_bound_uses_the_faster_end() -> None:
    """Joint 0 sweeps down past the box while joint 1 stays put: the bar, clear of the box
    at both ends, passes through it half way. The bound must count the moving end's speed
    (the still end alone would prove nothing): not certified, the box row failing."""
    p0 = np.array([[0.2, 0.0, 0.9], [1.5, 0.0, 0.5]])
    p1 = np.array([[0.2, 0.0, 0.1], [1.5, 0.0, 0.5]])
    robot = Robot("pivot", p0, np.array([[0, 1]]), ActuatorLimits(0.05, 5.0, diameter=0.04))
    opts = ConstraintOptions(ground=False, clearance=False, obstacles=OBSTACLES)
    cand = evaluate_constraints(robot, p0, opts)
    rows = cand.of_kind(ConstraintKind.OBSTACLE)
    g = np.array([evaluate_constraints(robot, p0 + t * (p1 - p0), opts).values[rows] for t in np.linspace(0, 1, 51)])
    assert g[0].min() > 0.1 and g[-1].min() > 0.1 and g.min() < -0.01  # the premise (inside: -diameter/2)
    kw = {"within": np.inf, "terrain": None, "ground": False, "clearance": False, "obstacles": OBSTACLES}
    cert = certify_segment(robot, p0, p1, cand, **kw)
    assert not cert.ok and cert.failing.tolist() == [int(rows[0])]


def test_obstacle_tolerance_and_window_are_inclusive() -> None:
    """A bar held still exactly ``atol`` (``2**-30``) inside the clearance above a box
    (dyadic sizes: every distance exact in binary) is satisfied, ``2 atol`` inside is not.
    A joint moving exactly the window (0.25 m) past an obstacle outside it is covered: its
    rows had ``g >= 0.25`` and keep ``g >= 0``. And a covered obstacle class does not undo
    another class's uncovered bound (the clearance window outgrown by a stretch)."""
    atol = 2.0**-30
    box = (Box(center=(0.5, 0.0, 0.5), size=(0.25, 0.25, 0.25)),)  # top at z = 0.625
    lim = ActuatorLimits(0.05, 5.0, diameter=0.0625)
    kw = {"terrain": None, "ground": False, "clearance": False, "obstacles": box, "atol": atol}
    opts = ConstraintOptions(ground=False, clearance=False, obstacles=box)
    for inside, ok in ((atol, True), (2 * atol, False)):
        z = 0.625 + 0.03125 - inside
        p0 = np.array([[0.0, 0.0, z], [1.0, 0.0, z]])
        robot = Robot("over", p0, np.array([[0, 1]]), lim)
        cand = evaluate_constraints(robot, p0, opts)
        cert = certify_segment(robot, p0, p0, cand, within=np.inf, **kw)
        assert cert.minima[ConstraintKind.OBSTACLE] == -inside  # the premise: exact
        assert cert.ok is ok and (cert.failing.size == 0) is ok
    p0 = np.array([[0.0, 0.0, 2.0], [1.0, 0.0, 2.0]])
    robot = Robot("high", p0, np.array([[0, 1]]), lim)
    cand = evaluate_constraints(robot, p0, opts, within=0.25)
    assert cand.of_kind(ConstraintKind.OBSTACLE).size == 0
    p1 = p0.copy()
    p1[1, 0] += 0.25
    cert = certify_segment(robot, p0, p1, cand, within=0.25, **kw)
    assert cert.ok and not cert.uncovered and cert.minima[ConstraintKind.OBSTACLE] == 0.0
    # Two bars 1 m apart, stretched by 0.04 m at each end of one: rel = 0.08 outgrows a
    # 0.05 m clearance window, while no joint moves more than 0.04 m (obstacles covered).
    q0 = np.array([[0.0, 0.0, 3.0], [1.0, 0.0, 3.0], [0.0, 0.0, 4.0], [1.0, 0.0, 4.0]])
    bars = Robot("bars", q0, np.array([[0, 1], [2, 3]]), lim)
    cand = evaluate_constraints(bars, q0, ConstraintOptions(ground=False, obstacles=box), within=0.05)
    q1 = q0 + np.array([[-0.04, 0.0, 0.0], [0.04, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    kw["clearance"] = True
    cert = certify_segment(bars, q0, q1, cand, within=0.05, **kw)
    assert cert.uncovered and not cert.ok
    assert cert.minima[ConstraintKind.OBSTACLE] > 0 and cert.minima[ConstraintKind.CLEARANCE] < 0


# --- end_rate_excess -------------------------------------------------------------------------


def end_rates_fd(p0: np.ndarray, p1: np.ndarray, edges: np.ndarray, dt: float, h: float = 1e-6) -> np.ndarray:
    """Signed rate (m/s) of each actuator at the end of the straight step, by a central
    difference of its length around ``s = 1`` (the line extended past its end)."""

    def lengths(s: float) -> np.ndarray:
        p = p0 + s * (p1 - p0)
        return np.linalg.norm(p[edges[:, 0]] - p[edges[:, 1]], axis=1)

    return (lengths(1.0 + h) - lengths(1.0 - h)) / (2 * h) / dt


@pytest.mark.parametrize("seed", range(4))
def test_end_rate_excess_against_finite_differences(seed: int) -> None:
    """Random steps: the rows reported are exactly the actuators whose end rate (finite
    differences) exceeds the limit, lengthening ones as ``k``, shortening ones as
    ``m + k``, each with its excess ``|rate| - vmax``; a limit above every end rate
    reports nothing."""
    rng = np.random.default_rng(seed)
    p0 = rng.normal(size=(6, 3))
    p1 = p0 + 0.1 * rng.normal(size=(6, 3))
    edges = np.array([[i, j] for i in range(6) for j in range(i + 1, 6)])
    m = edges.shape[0]
    rate = end_rates_fd(p0, p1, edges, DT)
    vmax = float(np.median(np.abs(rate)))
    out = end_rate_excess(p0, p1, edges, vmax, DT)
    assert out is not None
    rows, excess = out
    bad = np.flatnonzero(np.abs(rate) > vmax)
    expect = np.where(rate[bad] > 0, bad, m + bad)
    assert rows.tolist() == expect.tolist()
    np.testing.assert_allclose(excess, np.abs(rate[bad]) - vmax, rtol=0, atol=1e-7)
    assert np.all(excess > 0)
    assert end_rate_excess(p0, p1, edges, 1.01 * float(np.max(np.abs(rate))), DT) is None


def test_end_rate_excess_hand_made() -> None:
    """A perpendicular motion: the rate is 0 at the start and ``0.25 / hypot(1, 0.5) / dt``
    (2.236 m/s) at the end, reported as a lengthening row; the mirror motion (shortening)
    as ``m + k``. The limit is held to ``vmax (1 + rtol)``: an end rate a relative 1e-10
    above ``vmax`` passes, 1e-7 above does not. An actuator of zero length at the end
    (no direction) is not reported, without a warning."""
    edges = np.array([[0, 1]])
    p0 = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5]])
    p1 = np.array([[0.0, 0.0, 0.5], [1.0, 0.5, 0.5]])
    exact = 0.25 / np.hypot(1.0, 0.5) / DT
    rows, excess = end_rate_excess(p0, p1, edges, 1.0, DT)
    assert rows.tolist() == [0] and excess[0] == pytest.approx(exact - 1.0, rel=1e-12)
    # Joint 1 from (1, 0) to (0.6, 0.3): shortening at 0.15 / hypot(0.6, 0.3) / dt at the end.
    p2 = np.array([[0.0, 0.0, 0.5], [0.6, 0.3, 0.5]])
    back = 0.15 / np.hypot(0.6, 0.3) / DT
    assert end_rates_fd(p0, p2, edges, DT)[0] == pytest.approx(-back, rel=1e-6)
    rows, excess = end_rate_excess(p0, p2, edges, 1.0, DT)
    assert rows.tolist() == [1] and excess[0] == pytest.approx(back - 1.0, rel=1e-12)
    assert end_rate_excess(p0, p1, edges, exact * (1 - 1e-10), DT) is None
    assert end_rate_excess(p0, p1, edges, exact * (1 - 1e-7), DT) is not None
    assert end_rate_excess(p0, p1, edges, exact * (1 - 1e-7), DT, rtol=1e-6) is None
    z = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.5]])
    with np.errstate(all="raise"):
        assert end_rate_excess(p0, z, edges, 0.01, DT) is None
    # The limit is inclusive: a pure stretch 1 m -> 1.5 m in 0.5 s ends at exactly 1 m/s
    # (exact in binary): within vmax = 1 (rtol 0), over vmax = 0.99.
    s1 = np.array([[0.0, 0.0, 0.5], [1.5, 0.0, 0.5]])
    assert end_rate_excess(p0, s1, edges, 1.0, 0.5, rtol=0.0) is None
    rows, excess = end_rate_excess(p0, s1, edges, 0.99, 0.5, rtol=0.0)
    assert rows.tolist() == [0] and excess[0] == pytest.approx(0.01, rel=1e-12)
