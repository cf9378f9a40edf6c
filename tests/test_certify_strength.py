"""The step's own certifier against brute force (issue 22, item 3: mutants in step/certify.py).

Each property is checked against an independent method: dense sampling of the straight
motion with ``evaluate_constraints`` and pairwise brute force for the motion bounds, on
seeded random motions and on hand-made ones placed just inside and just outside a bound.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pytest

from larkit.constraints import ConstraintKind, ConstraintOptions, evaluate_constraints
from larkit.constraints.sweep import certify_motion
from larkit.errors import InputError
from larkit.model import ActuatorLimits, Robot
from larkit.step.certify import certify_segment, certify_step, motion_bounds, sweep_certifier
from larkit.step.cuts import Candidates, Cuts
from larkit.terrain import Slope, Step
from larkit.tolerances import TOL

SAMPLES = 401
LIMITS = ActuatorLimits(min_length=0.3, max_length=1.6, diameter=0.02)


def tetra() -> Robot:
    p = np.array([[0.0, 0.0, 0.1], [1.0, 0.0, 0.1], [0.5, 0.9, 0.1], [0.5, 0.3, 0.9]])
    e = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    return Robot("tetra", p, e, LIMITS)


def two_bars() -> Robot:
    """Two actuators sharing no joint: (0, 1) along x, (2, 3) along y, 0.3 m above it."""
    p = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.5, -0.5, 1.3], [0.5, 0.5, 1.3]])
    return Robot("bars", p, np.array([[0, 1], [2, 3]]), ActuatorLimits(min_length=0.05, max_length=5.0, diameter=0.02))


def sampled_rows(
    robot: Robot, p0: np.ndarray, p1: np.ndarray, opts: ConstraintOptions, samples: int = SAMPLES
) -> dict[tuple[int, ...], tuple[float, float]]:
    """Per constraint row ``(kind, *members)``: (smallest sampled value, its t) along ``p0 -> p1``."""
    out: dict[tuple[int, ...], tuple[float, float]] = {}
    for t in np.linspace(0.0, 1.0, samples):
        cs = evaluate_constraints(robot, p0 + t * (p1 - p0), opts)
        for i in range(len(cs)):
            key = (int(cs.kind[i]), *(int(m) for m in cs.members[i]))
            if key not in out or cs.values[i] < out[key][0]:
                out[key] = (float(cs.values[i]), float(t))
    return out


def sampled(robot: Robot, p0: np.ndarray, p1: np.ndarray, opts: ConstraintOptions) -> dict[int, tuple[float, float]]:
    """Per constraint kind: (smallest sampled value, its t) along ``p0 -> p1``."""
    out: dict[int, tuple[float, float]] = {}
    for key, v in sampled_rows(robot, p0, p1, opts).items():
        if key[0] not in out or v[0] < out[key[0]][0]:
            out[key[0]] = v
    return out


def certify(robot: Robot, p0: np.ndarray, p1: np.ndarray, opts: ConstraintOptions, within: float = np.inf):
    cand = evaluate_constraints(robot, p0, opts, within=within)
    cert = certify_segment(
        robot, p0, p1, cand, within=within, terrain=opts.terrain, ground=opts.ground, clearance=opts.clearance
    )
    return cand, cert


# --- motion_bounds -------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(6))
def test_motion_bounds_cover_every_pair_and_are_tight(seed: int) -> None:
    """``rel`` bounds every pairwise relative displacement and is within sqrt(3) of the
    largest (bounding-box centre); ``ground`` is the largest change of ``z - h`` on a slope
    (exact for a linear terrain), equal to brute force over the vertices."""
    rng = np.random.default_rng(seed)
    p0 = rng.normal(size=(7, 3))
    d = rng.normal(scale=0.2, size=(7, 3))
    rel, ground = motion_bounds(p0, p0 + d, None)
    pair = max(np.linalg.norm(d[i] - d[j]) for i in range(7) for j in range(7))
    assert pair <= rel + 1e-12
    assert rel <= np.sqrt(3.0) * pair + 1e-12
    assert ground == pytest.approx(np.max(np.abs(d[:, 2])), abs=1e-15)
    slope = Slope.from_angle(0.3, (1.0, 0.0))
    rel_s, ground_s = motion_bounds(p0, p0 + d, slope)
    assert rel_s == rel
    lip = np.tan(0.3)
    brute = np.max(np.abs(d[:, 2]) + lip * np.linalg.norm(d[:, :2], axis=1))
    assert ground_s == pytest.approx(brute, rel=1e-12)
    h = lambda p: p[:, 2] - slope.height(p[:, :2])  # noqa: E731
    assert np.max(np.abs(h(p0 + d) - h(p0))) <= ground_s + 1e-12


def test_motion_bounds_of_a_translation_and_of_no_motion() -> None:
    """A rigid translation changes no relative distance: ``rel == 0``; no motion: both 0."""
    p0 = np.random.default_rng(1).normal(size=(5, 3))
    rel, ground = motion_bounds(p0, p0 + np.array([0.3, -0.2, 0.1]), None)
    assert rel == pytest.approx(0.0, abs=1e-15) and ground == pytest.approx(0.1)
    assert motion_bounds(p0, p0, None) == (0.0, 0.0)
    # Two vertices moving apart by 0.4 m along x: the relative motion is exactly 0.4 m.
    q0 = np.zeros((2, 3))
    q1 = np.array([[-0.2, 0.0, 0.0], [0.2, 0.0, 0.0]])
    assert motion_bounds(q0, q1, None)[0] == pytest.approx(0.4, rel=1e-12)


# --- certify_segment against sampling -------------------------------------------------


@pytest.mark.parametrize("seed", range(8))
def test_certify_segment_matches_sampling(seed: int) -> None:
    """Random motions of a tetrahedron above a slope: the length minima are exact, the
    ground minimum (linear terrain) is the end points' minimum, every bound is at or below
    the sampled minimum, ``ok`` agrees with sampling, and the failing rows are exactly the
    rows that sampling finds violated."""
    rng = np.random.default_rng(seed)
    robot = tetra()
    p0 = robot.positions + np.array([0.0, 0.0, 0.2])
    p1 = p0 + rng.normal(scale=0.25, size=p0.shape)
    opts = ConstraintOptions(terrain=Slope.from_angle(0.1, (1.0, 1.0)), clearance=False)
    cand, cert = certify(robot, p0, p1, opts)
    ref = sampled(robot, p0, p1, opts)
    for kind in (ConstraintKind.MIN_LENGTH, ConstraintKind.MAX_LENGTH, ConstraintKind.GROUND):
        low = ref[int(kind)][0]
        assert cert.minima[kind] <= low + 1e-12
        assert cert.minima[kind] == pytest.approx(low, abs=1e-4)  # sampling spacing 1/400
    sampled_ok = all(ref[int(k)][0] >= -TOL.step_violation for k in ref if k != int(ConstraintKind.ANGLE))
    assert cert.ok == sampled_ok
    assert not cert.uncovered
    # The failing rows: each row's own sampled minimum below zero.
    rows = sampled_rows(robot, p0, p1, opts, samples=201)
    bad_rows = [
        i
        for i in range(len(cand))
        if int(cand.kind[i]) != int(ConstraintKind.ANGLE)
        and rows[(int(cand.kind[i]), *(int(m) for m in cand.members[i]))][0] < -1e-9
    ]
    assert sorted(cert.failing.tolist()) == bad_rows
    assert cert.failing.size == cert.worst_t.size
    # Each failing row is cut where it is smallest: its value at worst_t is its minimum.
    for i, t in zip(cert.failing, cert.worst_t, strict=True):
        assert 0.0 <= t <= 1.0
        at_t = evaluate_constraints(robot, p0 + t * (p1 - p0), opts)
        j = np.flatnonzero((at_t.kind == cand.kind[i]) & np.all(at_t.members == cand.members[i], axis=1))[0]
        key = (int(cand.kind[i]), *(int(m) for m in cand.members[i]))
        assert at_t.values[j] <= rows[key][0] + 1e-12


def test_seeded_motions_include_failures() -> None:
    """The premise of the test above: some seeds fail some class, some pass."""
    robot = tetra()
    oks = []
    for seed in range(8):
        rng = np.random.default_rng(seed)
        p0 = robot.positions + np.array([0.0, 0.0, 0.2])
        p1 = p0 + rng.normal(scale=0.25, size=p0.shape)
        opts = ConstraintOptions(terrain=Slope.from_angle(0.1, (1.0, 1.0)), clearance=False)
        oks.append(certify(robot, p0, p1, opts)[1].ok)
    assert any(oks) and not all(oks)


@pytest.mark.parametrize("kind", ["min", "max"])
@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_length_bound_threshold(kind: str, side: float) -> None:
    """A length that ends 1e-9 m inside its bound is certified; 1e-9 m outside is not, its
    row is the failing one, at ``t`` where it is smallest (``1`` for the end of a growing
    length). ``atol`` (1e-12) is far below the offset."""
    robot = Robot("bar", np.array([[0.0, 0.0, 0.5], [0.5, 0.0, 0.5]]), np.array([[0, 1]]), LIMITS)
    p0 = robot.positions
    target = (LIMITS.min_length if kind == "min" else LIMITS.max_length) + side * 1e-9
    p1 = np.array([[0.0, 0.0, 0.5], [target, 0.0, 0.5]])
    opts = ConstraintOptions()
    cand, cert = certify(robot, p0, p1, opts)
    inside = (side > 0) == (kind == "min")
    assert cert.ok is inside
    ck = ConstraintKind.MIN_LENGTH if kind == "min" else ConstraintKind.MAX_LENGTH
    expect = (target - LIMITS.min_length) if kind == "min" else (LIMITS.max_length - target)
    assert cert.minima[ck] == pytest.approx(expect, abs=1e-13)
    if inside:
        assert cert.failing.size == 0
    else:
        assert cert.failing.tolist() == cand.of_kind(ck).tolist()
        assert cert.worst_t.tolist() == [1.0]


def test_length_minimum_in_the_middle_is_cut_where_it_is() -> None:
    """A joint passing the other: the length's minimum is mid-motion (closed form t = 0.5)."""
    robot = Robot("passer", np.array([[0.0, 0.0, 0.5], [0.3, 0.1, 0.5]]), np.array([[0, 1]]), LIMITS)
    p0 = robot.positions
    p1 = np.array([[0.0, 0.0, 0.5], [-0.3, 0.1, 0.5]])
    cand, cert = certify(robot, p0, p1, ConstraintOptions())
    assert not cert.ok
    assert cert.minima[ConstraintKind.MIN_LENGTH] == pytest.approx(0.1 - LIMITS.min_length, abs=1e-12)
    assert cert.failing.tolist() == cand.of_kind(ConstraintKind.MIN_LENGTH).tolist()
    assert cert.worst_t == pytest.approx([0.5], abs=1e-12)
    # Not moving at all: b = 0, the length is its start value, certified, without a
    # RuntimeWarning from the closed form's 0 / 0 (the CLI's output stays clean).
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, still = certify(robot, p0, p0, ConstraintOptions())
    assert still.ok and still.minima[ConstraintKind.MIN_LENGTH] == pytest.approx(np.hypot(0.3, 0.1) - 0.3)


@pytest.mark.parametrize("start_low", [True, False])
def test_ground_flat_end_points_exact(start_low: bool) -> None:
    """Flat ground: a joint that ends (or starts) 1e-3 m below is the failing row, cut at
    that end; 1e-3 m above everywhere is certified with the exact minimum."""
    robot = Robot("bar", np.array([[0.0, 0.0, 0.2], [0.5, 0.0, 0.2]]), np.array([[0, 1]]), LIMITS)
    low = np.array([[0.0, 0.0, -1e-3], [0.5, 0.0, 0.2]])
    p0, p1 = (low, robot.positions) if start_low else (robot.positions, low)
    cand, cert = certify(robot, p0, p1, ConstraintOptions())
    assert not cert.ok
    assert cert.minima[ConstraintKind.GROUND] == pytest.approx(-1e-3, abs=1e-15)
    rows = cand.of_kind(ConstraintKind.GROUND)
    assert cert.failing.tolist() == [int(rows[cand.members[rows, 0] == 0][0])]
    assert cert.worst_t.tolist() == [0.0 if start_low else 1.0]
    high = low + np.array([0.0, 0.0, 2e-3])
    _, ok = certify(robot, robot.positions, high, ConstraintOptions())
    assert ok.ok and ok.minima[ConstraintKind.GROUND] == pytest.approx(1e-3, abs=1e-15)
    # Ground not enforced: the same motion is certified and no ground minimum is reported.
    _, off = certify(robot, p0, p1, ConstraintOptions(ground=False))
    assert off.ok and ConstraintKind.GROUND not in off.minima


def test_ground_nonlinear_terrain_bound_is_conservative_and_tight() -> None:
    """A step terrain: the certified ground minimum is at or below dense sampling, for a
    motion that clears the step (a proof: >= 0) and one that hits it (refined to
    ``max_depth``: within the bisection's resolution of the sampled minimum)."""
    terrain = Step(height_m=0.1, position=0.0, ramp=0.01)
    robot = Robot("climber", np.array([[-0.1, 0.0, 0.15], [-0.1, 0.5, 0.15]]), np.array([[0, 1]]), LIMITS)
    opts = ConstraintOptions(terrain=terrain, clearance=False)
    for z1, ok in ((0.16, True), (0.03, False)):
        p0 = np.array([[-0.1, 0.0, 0.05], [-0.1, 0.5, 0.05]]) if not ok else robot.positions
        p1 = np.array([[0.1, 0.0, 0.12], [0.1, 0.5, 0.12]]) if not ok else np.array([[0.1, 0.0, z1], [0.1, 0.5, z1]])
        _, cert = certify(robot, p0, p1, opts)
        low, t_low = sampled(robot, p0, p1, opts)[int(ConstraintKind.GROUND)]
        assert cert.minima[ConstraintKind.GROUND] <= low + 1e-12
        assert cert.ok is ok
        assert cert.minima[ConstraintKind.GROUND] >= (0.0 if ok else low - 2e-3)
        if not ok:
            assert cert.failing.size == 2
            assert np.all(np.abs(cert.worst_t - t_low) < 0.02)


def test_clearance_min_distance_is_a_tight_lower_bound() -> None:
    """Actuator (2, 3) descends towards (0, 1): to 0.05 m above it (certified), or through
    it to 0.3 m below (not). ``min_distance`` is at or below the sampled distance, and for
    the failing motion within the bisection's resolution of it, cut mid-motion."""
    robot = two_bars()
    p0 = robot.positions
    for z_end, ok in ((1.05, True), (0.7, False)):
        p1 = p0.copy()
        p1[2:, 2] = z_end
        opts = ConstraintOptions()
        cand, cert = certify(robot, p0, p1, opts)
        low = sampled(robot, p0, p1, opts)[int(ConstraintKind.CLEARANCE)][0]
        assert cert.minima[ConstraintKind.CLEARANCE] <= low + 1e-12
        assert cert.minima[ConstraintKind.CLEARANCE] >= (0.0 if ok else low - 1e-3)
        assert cert.min_distance == pytest.approx(cert.minima[ConstraintKind.CLEARANCE] + 0.02, abs=1e-15)
        assert cert.ok is ok
        rows = cand.of_kind(ConstraintKind.CLEARANCE)
        assert cert.failing.tolist() == ([] if ok else rows.tolist())
        if not ok:
            assert cert.worst_t == pytest.approx([0.5], abs=0.01)
    # Clearance not enforced: no distance and no clearance minimum.
    _, off = certify(robot, p0, p1, ConstraintOptions(clearance=False))
    assert np.isnan(off.min_distance) and ConstraintKind.CLEARANCE not in off.minima


def test_values1_give_the_same_certificate() -> None:
    """Passing the candidates' end values (``values1``) must not change the verdict."""
    robot = two_bars()
    p0 = robot.positions
    p1 = p0.copy()
    p1[2:, 2] = 0.7
    opts = ConstraintOptions()
    cand, ref = certify(robot, p0, p1, opts)
    g1 = evaluate_constraints(robot, p1, opts).values
    cert = certify_segment(robot, p0, p1, cand, within=np.inf, terrain=None, ground=True, clearance=True, values1=g1)
    assert cert.ok == ref.ok and cert.failing.tolist() == ref.failing.tolist()
    assert cert.minima == pytest.approx(ref.minima)


def test_uncovered_when_the_motion_outgrows_the_window() -> None:
    """Rows outside the candidate window are certified by the motion bound only: a motion
    larger than the window is ``uncovered`` (and not ok), also when the violated length
    is not a candidate; a motion well inside the window is covered."""
    robot = tetra()
    p0 = robot.positions + np.array([0.0, 0.0, 0.5])
    within = 0.05
    # Stretch actuator (2, 3) by pulling joint 3 up by 1 m: far beyond the window.
    p1 = p0.copy()
    p1[3, 2] += 1.0
    _, cert = certify(robot, p0, p1, ConstraintOptions(), within=within)
    assert cert.uncovered and not cert.ok
    # Only lengths enforced: the length rows are not candidates (all > within), still uncovered.
    opts = ConstraintOptions(ground=False, clearance=False)
    cand = evaluate_constraints(robot, p0, opts, within=within)
    assert len(cand.of_kind(ConstraintKind.MAX_LENGTH)) == 0
    cert = certify_segment(robot, p0, p1, cand, within=within, terrain=None, ground=False, clearance=False)
    assert cert.uncovered and not cert.ok
    # A 1 mm motion with a 0.05 m window: covered and certified.
    q1 = p0.copy()
    q1[3, 2] += 1e-3
    _, small = certify(robot, p0, q1, ConstraintOptions(), within=within)
    assert small.ok and not small.uncovered


def test_uncovered_ground_moving_sideways_onto_a_step() -> None:
    """A joint 0.08 m above flat ground, outside a 0.05 m window, moves sideways (no vertical
    motion) onto a 0.1 m step and ends 0.02 m inside it. Only the motion bound speaks for
    rows outside the window: it must count the terrain's slope (Lipschitz 10), so the
    motion is uncovered and not certified."""
    terrain = Step(height_m=0.1, position=0.0, ramp=0.01)
    robot = Robot("slider", np.array([[-0.1, 0.0, 0.08], [-0.1, 0.5, 0.08]]), np.array([[0, 1]]), LIMITS)
    opts = ConstraintOptions(terrain=terrain, clearance=False)
    p0 = robot.positions
    p1 = p0 + np.array([0.2, 0.0, 0.0])
    assert sampled(robot, p0, p1, opts)[int(ConstraintKind.GROUND)][0] < -0.01  # the premise
    cand, cert = certify(robot, p0, p1, opts, within=0.05)
    assert len(cand.of_kind(ConstraintKind.GROUND)) == 0
    assert cert.uncovered and not cert.ok
    assert cert.minima[ConstraintKind.GROUND] <= 0.05 - 10.0 * 0.2 + 1e-9


def test_uncovered_ground_on_a_nonlinear_terrain() -> None:
    """On a step terrain the ground rows outside the window are bounded by ``within - gmove``:
    a vertical drop larger than the window is uncovered; a small one is not."""
    terrain = Step(height_m=0.1, position=5.0, ramp=0.01)
    robot = tetra()
    p0 = robot.positions + np.array([0.0, 0.0, 1.0])
    opts = ConstraintOptions(terrain=terrain, clearance=False)
    within = 0.2
    _, big = certify(robot, p0, p0 - np.array([0.0, 0.0, 0.5]), opts, within=within)
    assert big.uncovered and not big.ok
    _, small = certify(robot, p0, p0 - np.array([0.0, 0.0, 0.01]), opts, within=within)
    assert small.ok and not small.uncovered


# --- certify_step: failures become cuts where they happen, or a shortened step ---------

DT = 0.1  # s


def _step_inputs(robot: Robot, p0: np.ndarray, p1: np.ndarray, opts: ConstraintOptions, W: float = np.inf):
    cand = Candidates(robot, p0, opts, activation=0.01, margin=1e-3, timings={"constraints": 0.0})
    cand.evaluate(W)
    return cand, Cuts(3 * p0.shape[0]), (p1 - p0).reshape(-1) / DT


def _row_of(cs, label: str) -> int:
    return next(i for i in range(len(cs)) if cs.describe(i) == label)


def assert_cuts_are_linearisations(robot: Robot, p0: np.ndarray, x_dot: np.ndarray, cuts: Cuts, opts) -> None:
    """Each cut is ``g(y) + J(y) (x - y) >= margin`` at ``y = p0 + tfac dt x_dot``: checked
    against ``evaluate_constraints`` at ``y``, the row found by its label."""
    for J, c, marg, tfac, lab in zip(cuts.J, cuts.c, cuts.marg, cuts.tfac, cuts.labels, strict=True):
        y = p0 + float(tfac[0]) * DT * x_dot.reshape(-1, 3)
        at_y = evaluate_constraints(robot, y, opts)
        i = _row_of(at_y, lab)
        np.testing.assert_allclose(c, -at_y.values[i] + at_y.jacobian[i] @ y.reshape(-1), atol=1e-12)
        np.testing.assert_allclose(J.toarray(), at_y.jacobian[i].toarray(), atol=1e-12)
        assert marg.tolist() == [1e-3]


@pytest.mark.parametrize("mode", ["own", "sweep"])
def test_certify_step_cuts_where_the_motion_fails(mode: str) -> None:
    """The crossing actuators: the verdict is not ok, and each cut is the failing row's
    linearisation ``g(y) + J (x - y) >= margin`` at the point ``y`` of the motion where it
    fails (checked against ``evaluate_constraints`` at ``y``), asked at that fraction."""
    robot = two_bars()
    p0 = robot.positions
    p1 = p0.copy()
    p1[2:, 2] = 0.7
    opts = ConstraintOptions()
    cand, cuts, x_dot = _step_inputs(robot, p0, p1, opts)
    messages: list[str] = []
    certifier = sweep_certifier("sweep") if mode == "sweep" else None
    v = certify_step(robot, p0, x_dot, DT, cand, cuts, opts, certifier, None, messages)
    assert v.ok is False and v.dt == DT and np.array_equal(v.positions, p1)
    assert v.failure.startswith("motion between steps not certified")
    assert cuts.count >= 1 and all("clearance" in lab for lab in cuts.labels)
    assert all(0.4 < float(tf[0]) < 0.6 for tf in cuts.tfac)  # the bars cross half-way
    assert_cuts_are_linearisations(robot, p0, x_dot, cuts, opts)
    if mode == "sweep":
        res = certify_motion(robot, p0, p1, opts)
        assert v.min_clearance == pytest.approx(res.min_clearance + robot.limits.diameter)
    else:
        assert v.min_clearance < robot.limits.diameter


@pytest.mark.parametrize("mode", ["own", "sweep"])
def test_certify_step_accepts_a_feasible_motion(mode: str) -> None:
    """Bars descending to 0.05 m apart: certified, the step unchanged, no cut, and the
    reported clearance is a lower bound of the sampled smallest distance."""
    robot = two_bars()
    p0 = robot.positions
    p1 = p0.copy()
    p1[2:, 2] = 1.05
    opts = ConstraintOptions()
    cand, cuts, x_dot = _step_inputs(robot, p0, p1, opts)
    certifier = sweep_certifier("sweep") if mode == "sweep" else None
    v = certify_step(robot, p0, x_dot, DT, cand, cuts, opts, certifier, None, [])
    assert v.ok and v.dt == DT and v.failure == "" and cuts.count == 0
    np.testing.assert_allclose(v.positions, p1, atol=1e-15)
    low = sampled(robot, p0, p1, opts)[int(ConstraintKind.CLEARANCE)][0] + robot.limits.diameter
    assert 0.02 < v.min_clearance <= low + 1e-12


@pytest.mark.parametrize("mode", ["own", "sweep"])
@pytest.mark.parametrize("kind", ["min_length", "ground"])
def test_certify_step_cuts_each_class(kind: str, mode: str) -> None:
    """A length dipping below its minimum and a joint dipping into a step terrain are cut
    as such (for the sweep certifier: its class names map onto the step's rows), at the
    point of the motion where they fail."""
    if kind == "min_length":
        lim = ActuatorLimits(min_length=0.2, max_length=5.0, diameter=0.02)
        robot = Robot("passer", np.array([[0.0, 0.0, 0.5], [0.3, 0.1, 0.5]]), np.array([[0, 1]]), lim)
        p0, p1 = robot.positions, np.array([[0.0, 0.0, 0.5], [-0.3, 0.1, 0.5]])
        opts = ConstraintOptions()
    else:
        robot = Robot("climber", np.array([[-0.1, 0.0, 0.05], [-0.1, 0.5, 0.05]]), np.array([[0, 1]]), LIMITS)
        p0, p1 = robot.positions, np.array([[0.1, 0.0, 0.12], [0.1, 0.5, 0.12]])
        opts = ConstraintOptions(terrain=Step(height_m=0.1, position=0.0, ramp=0.01))
    cand, cuts, x_dot = _step_inputs(robot, p0, p1, opts)
    certifier = sweep_certifier("sweep") if mode == "sweep" else None
    v = certify_step(robot, p0, x_dot, DT, cand, cuts, opts, certifier, None, [])
    assert v.ok is False and cuts.count >= 1
    word = "min length" if kind == "min_length" else "ground"
    assert all(word in lab.replace("_", " ") for lab in cuts.labels), cuts.labels
    # Lengths and a ramp are not linear in x: the cut depends on where it is taken.
    assert_cuts_are_linearisations(robot, p0, x_dot, cuts, opts)
    assert all(0.05 < float(tf[0]) < 0.95 for tf in cuts.tfac)


def test_certify_step_sweep_shortens_when_it_cannot_cut() -> None:
    """A joint angle closing mid-step (the step has no cut for angles between steps): the
    sweep certifier's proven prefix is taken, ``dt`` becomes ``0.99 t_safe dt``, the end
    is on the asked line and feasible by sampling, and a message says so."""
    limits = ActuatorLimits(min_length=0.05, max_length=5.0, diameter=0.02, min_angle=0.3)
    robot = Robot("swing", np.array([[0, 0, 0.5], [1, 0, 0.5], [2, 1, 0.5]], float), np.array([[0, 1], [0, 2]]), limits)
    p0 = robot.positions
    p1 = p0.copy()
    p1[2, 1] = -1.0
    opts = ConstraintOptions()
    cand, cuts, x_dot = _step_inputs(robot, p0, p1, opts)
    messages: list[str] = []
    res = certify_motion(robot, p0, p1, opts)
    assert 0.1 < res.t_safe < 1.0
    v = certify_step(robot, p0, x_dot, DT, cand, cuts, opts, sweep_certifier("sweep"), None, messages)
    assert v.ok and cuts.count == 0
    assert v.dt == pytest.approx(0.99 * res.t_safe * DT, rel=1e-12)
    np.testing.assert_allclose(v.positions, p0 + v.dt * x_dot.reshape(-1, 3), atol=1e-15)
    assert min(sampled(robot, p0, v.positions, opts).values())[0] >= -TOL.feasibility_atol
    assert messages == [f"step shortened to the certified part of the motion ({res.t_safe:.3f})"]
    assert v.min_clearance == pytest.approx(res.min_clearance + limits.diameter, rel=1e-12)


def test_certify_step_sweep_without_clearance_reports_no_distance() -> None:
    """Clearance not enforced: the sweep certifier has no clearance bound (``inf``) and the
    verdict's distance is ``nan`` (not computed), not an infinite distance."""
    robot = two_bars()
    p0 = robot.positions
    p1 = p0.copy()
    p1[2:, 2] = 0.7  # through each other: allowed when clearance is off
    opts = ConstraintOptions(clearance=False)
    cand, cuts, x_dot = _step_inputs(robot, p0, p1, opts)
    assert certify_motion(robot, p0, p1, opts).min_clearance == np.inf
    v = certify_step(robot, p0, x_dot, DT, cand, cuts, opts, sweep_certifier("sweep"), None, [])
    assert v.ok and np.isnan(v.min_clearance)


def test_certify_step_widens_the_window_when_uncovered() -> None:
    """The own certifier with a motion larger than the candidate window: the window is
    doubled (the rows outside it were not bounded) and the motion is not certified."""
    robot = tetra()
    p0 = robot.positions + np.array([0.0, 0.0, 0.5])
    p1 = p0.copy()
    p1[3, 2] += 1.0
    opts = ConstraintOptions()
    cand, cuts, x_dot = _step_inputs(robot, p0, p1, opts, W=0.05)
    v = certify_step(robot, p0, x_dot, DT, cand, cuts, opts, None, None, [])
    assert v.ok is False and cand.W == pytest.approx(0.1)


def test_sweep_certifier_modes(monkeypatch: pytest.MonkeyPatch) -> None:
    """``auto`` and ``sweep`` give ``certify_motion``, other modes the own certifier; when the
    sweep module cannot be imported, ``auto`` falls back and ``sweep`` is a one-line InputError."""
    assert sweep_certifier("sweep") is certify_motion and sweep_certifier("auto") is certify_motion
    assert sweep_certifier("own") is None and sweep_certifier("off") is None
    monkeypatch.setitem(sys.modules, "larkit.constraints.sweep", None)
    assert sweep_certifier("auto") is None
    line = r"^StepOptions\.certify='sweep': larkit\.constraints\.sweep is not available$"
    with pytest.raises(InputError, match=line):
        sweep_certifier("sweep")


def test_certify_step_failure_names_the_first_three_failures() -> None:
    """Four classes fail (a length too short, one too long, two joints under the ground):
    the one-line reason names the sweep certifier's first three failures, '; '-separated."""
    robot = two_bars()
    p0 = robot.positions
    p1 = p0.copy()
    p1[0, 2] = -0.1
    p1[1] = [0.02, 0.0, -0.1]
    p1[2:, 2] = 0.7
    p1[2, 1], p1[3, 1] = -3.0, 3.0
    opts = ConstraintOptions()
    res = certify_motion(robot, p0, p1, opts)
    assert len(res.failures) == 4
    cand, cuts, x_dot = _step_inputs(robot, p0, p1, opts)
    v = certify_step(robot, p0, x_dot, DT, cand, cuts, opts, sweep_certifier("sweep"), None, [])
    assert v.ok is False and "\n" not in v.failure
    prefix = "motion between steps not certified: "
    assert v.failure.startswith(prefix)
    assert v.failure.removeprefix(prefix).split("; ") == res.failures[:3]


def three_bars() -> Robot:
    p = np.array([[0.0, 0.0, 0.5], [0.5, 0.0, 0.5], [0.0, 1.0, 0.5], [0.5, 1.0, 0.5], [0.0, 2.0, 0.5], [0.5, 2.0, 0.5]])
    return Robot("bars3", p, np.array([[0, 1], [2, 3], [4, 5]]), LIMITS)


def test_bounds_hold_to_round_off_only() -> None:
    """Values down to ``-atol`` (1e-12, round-off of a vertex held at a bound) are satisfied:
    lengths ending 5e-13 m beyond either bound are certified; a length exactly at its bound
    is not reported failing when another one fails; a joint resting on the ground
    (z = 0 exactly) is certified."""
    robot = three_bars()
    p0 = robot.positions
    opts = ConstraintOptions(clearance=False)
    p1 = p0.copy()
    p1[1, 0] = LIMITS.min_length - 5e-13
    p1[3, 0] = LIMITS.max_length + 5e-13
    _, cert = certify(robot, p0, p1, opts)
    assert cert.ok and cert.failing.size == 0
    assert -1e-12 < cert.minima[ConstraintKind.MIN_LENGTH] < 0 and -1e-12 < cert.minima[ConstraintKind.MAX_LENGTH] < 0
    # Exactly at the bounds (sqrt(x^2) == x in IEEE arithmetic), and bar (4, 5) too short.
    p1 = p0.copy()
    p1[1, 0] = LIMITS.min_length
    p1[3, 0] = LIMITS.max_length
    p1[5, 0] = 0.1
    cand, cert = certify(robot, p0, p1, opts)
    assert not cert.ok
    short = cand.of_kind(ConstraintKind.MIN_LENGTH)
    assert cert.failing.tolist() == short[cand.members[short, 0] == 2].tolist()
    # Resting on the ground and staying there while the other joints move.
    p0g = p0.copy()
    p0g[:, 2] = 0.0
    p1g = p0g.copy()
    p1g[1, 0] = 0.45
    _, cert = certify(robot, p0g, p1g, opts)
    assert cert.ok and cert.minima[ConstraintKind.GROUND] == 0.0


def test_lengths_only_feasible_motion() -> None:
    """Only lengths enforced and none failing: ok, with empty (and equally long) failures."""
    robot = tetra()
    p0 = robot.positions
    p1 = p0 + np.array([0.01, 0.0, 0.0])
    cand = evaluate_constraints(robot, p0, ConstraintOptions(ground=False, clearance=False))
    cert = certify_segment(robot, p0, p1, cand, within=np.inf, terrain=None, ground=False, clearance=False)
    assert cert.ok and not cert.uncovered
    assert cert.failing.size == 0 and cert.worst_t.size == 0 and cert.failing.dtype == np.int64


@pytest.mark.parametrize("clearance", [False, True])
def test_uncovered_translation_below_flat_ground(clearance: bool) -> None:
    """A rigid translation 0.6 m down (no relative motion, rel = 0) through flat ground from
    0.5 m: the ground rows were outside the 0.05 m window, so the motion is uncovered (also
    when the clearance rows, bounded by rel = 0, are covered)."""
    robot = tetra()
    p0 = robot.positions + np.array([0.0, 0.0, 0.4])
    p1 = p0 - np.array([0.0, 0.0, 0.6])
    cand, cert = certify(robot, p0, p1, ConstraintOptions(clearance=clearance), within=0.05)
    assert len(cand.of_kind(ConstraintKind.GROUND)) == 0
    assert cert.uncovered and not cert.ok


def test_step_terrain_one_joint_dips_one_rests() -> None:
    """Step terrain: joint 0 crosses the step's edge below its top (fails, the only failing
    row) while joint 1 stays on the top; a joint held at exactly the top's height (g = 0) is
    satisfied."""
    terrain = Step(height_m=0.1, position=0.0, ramp=0.01)
    p0 = np.array([[-0.1, 0.0, 0.05], [0.5, 0.0, 0.1]])
    robot = Robot("two", p0, np.array([[0, 1]]), ActuatorLimits(min_length=0.05, max_length=5.0, diameter=0.02))
    p1 = np.array([[0.1, 0.0, 0.12], [0.5, 0.0, 0.1]])
    opts = ConstraintOptions(terrain=terrain, clearance=False)
    assert terrain.height(p0[1:, :2])[0] == 0.1
    cand, cert = certify(robot, p0, p1, opts)
    rows = cand.of_kind(ConstraintKind.GROUND)
    assert not cert.ok
    assert cert.failing.tolist() == rows[cand.members[rows, 0] == 0].tolist()
    # Joint 1 held resting on the top (lip 0 there), joint 0 moving 0.2 m above it: certified.
    r0 = np.array([[0.5, 0.0, 0.3], [0.7, 0.0, 0.1]])
    _, rest = certify(robot, r0, r0 + np.array([[0.1, 0.0, 0.0], [0.0, 0.0, 0.0]]), opts)
    assert rest.ok and rest.minima[ConstraintKind.GROUND] == 0.0


def test_clearance_among_three_bars() -> None:
    """Three bars; bar 0 rotates (its ends move differently) down through bar 1 while bar 2
    is far: the only failing row is the pair (0, 1). Bars ending exactly a diameter apart
    (0.0625 m, exact in binary) are certified."""
    p = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.5, -0.5, 0.8], [0.5, 0.5, 0.8], [5.0, 0, 1.0], [6.0, 0, 1.0]])
    lim = ActuatorLimits(min_length=0.05, max_length=5.0, diameter=0.0625)
    robot = Robot("bars3", p, np.array([[0, 1], [2, 3], [4, 5]]), lim)
    opts = ConstraintOptions(ground=False)
    p1 = p.copy()
    p1[0, 2], p1[1, 2] = 0.4, 0.8  # bar 0 tilts and drops: crosses bar 1 near x = 0.5
    p1[2, 2], p1[3, 2] = 0.75, 0.85  # bar 1 tilts too
    cand, cert = certify(robot, p, p1, opts)
    rows = cand.of_kind(ConstraintKind.CLEARANCE)
    pair = rows[(cand.members[rows, 0] == 0) & (cand.members[rows, 1] == 1)]
    assert not cert.ok and cert.failing.tolist() == pair.tolist()
    low, t_low = sampled(robot, p, p1, opts)[int(ConstraintKind.CLEARANCE)]
    assert cert.minima[ConstraintKind.CLEARANCE] <= low + 1e-12
    assert abs(float(cert.worst_t[0]) - t_low) < 0.02
    touch = p.copy()
    touch[2:4, 2] = 1.0 - 0.0625  # bar 1 exactly a diameter below bar 0
    _, ok = certify(robot, p, touch, opts)
    assert ok.ok and ok.minima[ConstraintKind.CLEARANCE] >= 0.0


def test_ground_lipschitz_is_each_joints_own() -> None:
    """A joint close above a step's top is certified only if its bound uses its own motion:
    held still 1e-3 m above while the other joint travels 1 m (Lipschitz 0 for it), or rising
    straight up from 1e-4 m above (no horizontal term). Pooling the joints' motions or
    counting vertical motion against the terrain's slope (15) would refuse both."""
    terrain = Step(height_m=0.1, position=0.0, ramp=0.01)
    opts = ConstraintOptions(terrain=terrain, clearance=False)
    lim = ActuatorLimits(min_length=0.05, max_length=5.0, diameter=0.02)
    p0 = np.array([[-3.0, 0.0, 0.5], [0.7, 0.0, 0.101]])
    robot = Robot("pair", p0, np.array([[0, 1]]), lim)
    _, held = certify(robot, p0, p0 + np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), opts)
    assert held.ok
    q0 = np.array([[-3.0, 0.0, 0.5], [0.7, 0.0, 0.1001]])
    _, rising = certify(robot, q0, q0 + np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.1]]), opts)
    assert rising.ok


def test_length_cut_where_its_own_minimum_is() -> None:
    """Two actuators: (0, 1) passes its minimum half-way, (0, 2) keeps its length. The cut
    of (0, 1) is at its own minimiser t = 0.5, not another actuator's."""
    p0 = np.array([[0.0, 0.0, 0.5], [0.3, 0.1, 0.5], [0.0, 1.0, 0.5]])
    robot = Robot("vee", p0, np.array([[0, 1], [0, 2]]), LIMITS)
    p1 = p0.copy()
    p1[1, 0] = -0.3
    cand, cert = certify(robot, p0, p1, ConstraintOptions(clearance=False))
    assert cert.failing.tolist() == cand.of_kind(ConstraintKind.MIN_LENGTH)[:1].tolist()
    assert cert.worst_t == pytest.approx([0.5], abs=1e-12)


def test_uncovered_clearance_outside_the_window() -> None:
    """Bar (2, 3) starts 0.3 m above bar (0, 1), outside a 0.05 m window, and sweeps down
    through it: no clearance row is a candidate, only the motion bound (within - rel < 0)
    can refuse the motion, and it must."""
    robot = two_bars()
    p0 = robot.positions
    p1 = p0.copy()
    p1[2:, 2] = 0.7
    cand, cert = certify(robot, p0, p1, ConstraintOptions(ground=False), within=0.05)
    assert len(cand.of_kind(ConstraintKind.CLEARANCE)) == 0
    assert cert.uncovered and not cert.ok
    assert cert.minima[ConstraintKind.CLEARANCE] < 0


@pytest.mark.parametrize(("move", "uncovered"), [(0.4, True), (0.22, False)])
def test_uncovered_follows_the_motion_against_the_window(move: float, uncovered: bool) -> None:
    """A candidate length fails (0.5 m -> below 0.3 m, window 0.25 m): the rows outside the
    window are unbounded when the motion (0.4 m) exceeds the window, bounded when it
    (0.22 m) does not."""
    robot = Robot("bar", np.array([[0.0, 0.0, 0.5], [0.5, 0.0, 0.5]]), np.array([[0, 1]]), LIMITS)
    p0 = robot.positions
    p1 = p0.copy()
    p1[1, 0] -= move
    opts = ConstraintOptions(ground=False, clearance=False)
    cand = evaluate_constraints(robot, p0, opts, within=0.25)
    assert len(cand.of_kind(ConstraintKind.MIN_LENGTH)) == 1
    cert = certify_segment(robot, p0, p1, cand, within=0.25, terrain=None, ground=False, clearance=False)
    assert not cert.ok and cert.uncovered is uncovered


# --- the tolerance is inclusive: g >= -atol is satisfied (the module's contract) ---------


@pytest.mark.parametrize("kind", ["min", "max"])
def test_a_length_exactly_atol_beyond_its_bound_is_satisfied(kind: str) -> None:
    """A bar ending exactly ``atol`` beyond its bound is certified, as ``g >= -atol`` says;
    twice that is not. Bounds 0.25 m and 1.5 m and ``atol = 2**-30`` are dyadic, so every
    length and difference here is exact in binary (the bar lies along x, from 0.5 m or 1 m:
    the end's offset is exact by Sterbenz's lemma)."""
    atol = 2.0**-30
    lim = ActuatorLimits(min_length=0.25, max_length=1.5, diameter=0.02)
    L0 = 0.5 if kind == "min" else 1.0
    robot = Robot("bar", np.array([[0.0, 0.0, 0.5], [L0, 0.0, 0.5]]), np.array([[0, 1]]), lim)
    p0 = robot.positions
    cand = evaluate_constraints(robot, p0, ConstraintOptions(clearance=False))
    for over, ok in ((atol, True), (2 * atol, False)):
        x = lim.min_length - over if kind == "min" else lim.max_length + over
        p1 = np.array([[0.0, 0.0, 0.5], [x, 0.0, 0.5]])
        cert = certify_segment(
            robot, p0, p1, cand, within=np.inf, terrain=None, ground=True, clearance=False, atol=atol
        )
        ck = ConstraintKind.MIN_LENGTH if kind == "min" else ConstraintKind.MAX_LENGTH
        assert cert.minima[ck] == -over  # the premise: exact
        assert cert.ok is ok and (cert.failing.size == 0) is ok


def test_ground_exactly_atol_below_is_satisfied_on_flat_and_stepped_ground() -> None:
    """A joint held exactly ``atol`` below the ground (flat, or the low side of a step
    terrain where the height is exactly 0) while the other joint moves: certified, with the
    ground minimum ``-atol``; ``2 atol`` below is not."""
    atol = TOL.step_violation
    for terrain in (None, Step(height_m=0.1, position=5.0, ramp=0.01)):
        opts = ConstraintOptions(terrain=terrain, clearance=False)
        for depth, ok in ((atol, True), (2 * atol, False)):
            p0 = np.array([[0.0, 0.0, -depth], [0.5, 0.0, 0.5]])
            robot = Robot("held", p0, np.array([[0, 1]]), LIMITS)
            p1 = p0 + np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
            _, cert = certify(robot, p0, p1, opts)
            assert cert.minima[ConstraintKind.GROUND] == -depth
            assert cert.ok is ok, (terrain, depth)


def test_ground_window_exactly_used_up_is_covered() -> None:
    """Step terrain, window 0.5 m, a rigid drop of exactly 0.5 m from 1 m up (exact in
    binary): rows outside the window had ``g >= 0.5`` and fall by at most 0.5, so they stay
    ``>= 0``: covered and certified. A drop of 0.5 m plus 1 mm is not covered."""
    terrain = Step(height_m=0.1, position=5.0, ramp=0.01)
    p0 = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.5, 1.0, 1.0]])
    robot = Robot("tri", p0, np.array([[0, 1], [1, 2], [0, 2]]), LIMITS)
    opts = ConstraintOptions(terrain=terrain, clearance=False)
    for drop, covered in ((0.5, True), (0.501, False)):
        cand, cert = certify(robot, p0, p0 - np.array([0.0, 0.0, drop]), opts, within=0.5)
        assert len(cand.of_kind(ConstraintKind.GROUND)) == 0
        assert cert.uncovered is not covered and cert.ok is covered


def test_clearance_tolerance_and_window_are_inclusive() -> None:
    """Two parallel bars held still exactly ``atol`` closer than a diameter (0.0625 m and
    ``atol = 2**-30``: exact in binary) are satisfied, ``2 atol`` closer are not. Clearance
    rows outside a 0.5 m window with a relative motion of exactly 0.5 m (bar (0, 1)
    stretched by 0.25 m at each end) are covered: they had ``g >= 0.5`` and keep ``g >= 0``."""
    atol = 2.0**-30
    lim = ActuatorLimits(min_length=0.05, max_length=5.0, diameter=0.0625)
    e = np.array([[0, 1], [2, 3]])
    for closer, ok in ((atol, True), (2 * atol, False)):
        z = 1.0 - (0.0625 - closer)
        p0 = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 0.0, z], [1.0, 0.0, z]])
        robot = Robot("parallel", p0, e, lim)
        cand = evaluate_constraints(robot, p0, ConstraintOptions(ground=False))
        cert = certify_segment(
            robot, p0, p0, cand, within=np.inf, terrain=None, ground=False, clearance=True, atol=atol
        )
        assert cert.minima[ConstraintKind.CLEARANCE] == -closer  # the premise: exact
        assert cert.ok is ok and (cert.failing.size == 0) is ok
    p0 = np.array([[0.0, 0.0, 2.0], [1.0, 0.0, 2.0], [0.0, 0.0, 1.0], [1.0, 0.0, 1.0]])
    robot = Robot("apart", p0, e, lim)
    cand = evaluate_constraints(robot, p0, ConstraintOptions(ground=False), within=0.5)
    assert len(cand.of_kind(ConstraintKind.CLEARANCE)) == 0
    p1 = p0 + np.array([[-0.25, 0.0, 0.0], [0.25, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert motion_bounds(p0, p1, None)[0] == 0.5
    cert = certify_segment(robot, p0, p1, cand, within=0.5, terrain=None, ground=False, clearance=True)
    assert cert.ok and not cert.uncovered and cert.minima[ConstraintKind.CLEARANCE] == 0.0


def test_length_window_used_up_exactly_is_covered() -> None:
    """A candidate length fails (0.5 m -> 0.25 m, minimum 0.3 m) with a window of 0.25 m
    and a relative motion of exactly 0.25 m (exact in binary): the rows outside the window
    had ``g >= 0.25`` and keep ``g >= 0``, so they are covered (not uncovered), while the
    failing length makes the motion not ok."""
    robot = Robot("bar", np.array([[0.0, 0.0, 0.5], [0.5, 0.0, 0.5]]), np.array([[0, 1]]), LIMITS)
    p0 = robot.positions
    p1 = p0.copy()
    p1[1, 0] = 0.25
    assert motion_bounds(p0, p1, None)[0] == 0.25
    opts = ConstraintOptions(ground=False, clearance=False)
    cand = evaluate_constraints(robot, p0, opts, within=0.25)
    cert = certify_segment(robot, p0, p1, cand, within=0.25, terrain=None, ground=False, clearance=False)
    assert not cert.ok and not cert.uncovered
    assert cert.failing.tolist() == cand.of_kind(ConstraintKind.MIN_LENGTH).tolist()


def test_uncovered_is_never_ok_even_by_round_off() -> None:
    """``ok`` means every class is certified, inside and outside the window: a motion that
    outgrows the clearance window by only ``atol`` (``2**-30``, exact in binary) is
    uncovered, so not ok, though its bound ``within - rel = -atol`` is within the
    tolerance."""
    atol = 2.0**-30
    p0 = np.array([[0.0, 0.0, 2.0], [1.0, 0.0, 2.0], [0.0, 0.0, 1.0], [1.0, 0.0, 1.0]])
    robot = Robot("apart", p0, np.array([[0, 1], [2, 3]]), ActuatorLimits(0.05, 5.0, diameter=0.0625))
    cand = evaluate_constraints(robot, p0, ConstraintOptions(ground=False), within=0.5)
    p1 = p0.copy()
    p1[1, 0] += 0.5 + atol
    assert motion_bounds(p0, p1, None)[0] == 0.5 + atol
    cert = certify_segment(robot, p0, p1, cand, within=0.5, terrain=None, ground=False, clearance=True, atol=atol)
    assert cert.uncovered and not cert.ok
    assert cert.minima[ConstraintKind.CLEARANCE] == -atol and cert.failing.size == 0
