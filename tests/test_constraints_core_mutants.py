"""evaluate_constraints' own checks and its ``within`` filter, and the Verlet list's reuse test.

The ``within`` filter against the unfiltered evaluation (every row with ``g < within``, the
same values, members and Jacobian rows, in the same order); the Verlet list against the
brute-force list of pairs within the threshold when a threshold just above the list's is
asked at the same positions (the reuse test's round-off slack must not shrink below zero).
"""

from __future__ import annotations

import numpy as np
import pytest

from larkit.constraints import ConstraintKind, ConstraintOptions, ForceOptions, broadphase, evaluate_constraints
from larkit.constraints.obstacles import Box, Cylinder
from larkit.errors import InputError
from larkit.model import ActuatorLimits, Robot
from larkit.robots import get_robot
from larkit.terrain import Slope


@pytest.mark.parametrize("bad", [-0.1, -1e-9, np.pi, 3.5, np.inf, np.nan])
def test_min_angle_outside_zero_to_pi_is_refused_by_name(bad: float) -> None:
    robot = get_robot("tetrahedron")
    with pytest.raises(InputError, match=r"^min_angle: must be in \[0, pi\) rad, got "):
        evaluate_constraints(robot, robot.positions, ConstraintOptions(min_angle=bad))


def test_min_angle_just_inside_the_range_is_accepted() -> None:
    robot = get_robot("tetrahedron")
    for ok in (0.0, np.nextafter(np.pi, 0.0)):
        cs = evaluate_constraints(robot, robot.positions, ConstraintOptions(min_angle=ok))
        assert (cs.of_kind(ConstraintKind.ANGLE).size > 0) == (ok > 0)


def _scene() -> tuple[Robot, np.ndarray, ConstraintOptions]:
    """A braced cube on a slope with forces, joint angles and two obstacles near some actuators."""
    robot = get_robot("braced-cube")
    slope = Slope((0.1, -0.05), 0.0)
    pos = robot.positions.copy()
    pos[:, 2] += slope.height(pos[:, :2]) - pos[:, 2].min()
    lim = ActuatorLimits(0.5, 2.0, 0.05, min_angle=0.3, max_compression=200.0, max_tension=150.0)
    robot = Robot("cube", pos, robot.edges, lim, np.full(robot.n_vertices, 1.0))
    c = pos.mean(axis=0)
    obstacles = (
        Box((c[0] + 0.9, c[1], c[2]), (0.4, 0.5, 0.6), yaw=0.3),
        Cylinder((c[0] - 0.85, c[1] + 0.1), 0.2, c[2] - 0.5, c[2] + 0.3),
    )
    opts = ConstraintOptions(terrain=slope, forces=ForceOptions(mu=0.5), obstacles=obstacles)
    return robot, pos, opts


@pytest.mark.parametrize("within", [-1e-12, 0.0, 0.05, 0.3, 1.0])
def test_within_keeps_exactly_the_rows_below_it(within: float) -> None:
    robot, pos, opts = _scene()
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = pos + 0.03 * rng.normal(size=pos.shape)
        full = evaluate_constraints(robot, x, opts)
        assert {int(k) for k in full.kind} == {int(k) for k in ConstraintKind}  # every class present
        keep = np.flatnonzero(full.values < within)
        cut = evaluate_constraints(robot, x, opts, within=within)
        assert cut.kind.tolist() == full.kind[keep].tolist()
        assert cut.members.tolist() == full.members[keep].tolist()
        np.testing.assert_allclose(cut.values, full.values[keep], rtol=0, atol=1e-12)
        np.testing.assert_allclose(cut.jacobian.toarray(), full.jacobian[keep].toarray(), rtol=0, atol=1e-9)


def _two_bars(x0: float, gap: float) -> tuple[np.ndarray, np.ndarray]:
    """Two collinear unit actuators along x from ``x0``, ``gap`` apart: their distance is ``gap``."""
    pos = np.array([[x0, 0, 0], [x0 + 1, 0, 0], [x0 + 1 + gap, 0, 0], [x0 + 2 + gap, 0, 0]], float)
    return pos, np.array([[0, 1], [2, 3]])


@pytest.mark.parametrize("x0", [1e4, 2e5])
def test_verlet_list_is_not_reused_for_a_threshold_above_it(monkeypatch: pytest.MonkeyPatch, x0: float) -> None:
    """Built at one threshold, asked at the same positions for a threshold just above the
    list's reach: the pair between the two must be found (brute force: it is closer than the
    threshold asked), so the list may not be reused."""
    monkeypatch.setattr(broadphase, "_VERLET", {})
    gap = 0.5
    pos, edges = _two_bars(x0, gap)
    slack = 1e-12 * (1.0 + x0 + 2 + gap)  # candidate_pairs' round-off slack at these positions
    reach = 4.0 * broadphase.VERLET_SKIN * 0.5  # the list's skin: 4 skin max(half-length)
    # the list reaches 1e-9 short of the pair, then a threshold 1e-10 beyond the pair is asked
    first = gap - reach - slack - 1e-9
    assert broadphase.candidate_pairs(pos, edges, first, method="verlet").shape == (0, 2)
    assert broadphase.candidate_pairs(pos, edges, first, method="tree").shape == (0, 2)
    asked = gap + 1e-10
    got = broadphase.candidate_pairs(pos, edges, asked, method="verlet")
    assert got.tolist() == [[0, 1]]  # at distance gap < asked
    assert broadphase.candidate_pairs(pos, edges, asked, method="tree").tolist() == [[0, 1]]


def test_rows_name_their_constraint_word_for_word_and_kinds_are_int8() -> None:
    robot, pos, opts = _scene()
    cs = evaluate_constraints(robot, pos + 0.01, opts)
    assert cs.kind.dtype == np.int8  # documented
    e = robot.edges

    def edge(k: int) -> str:
        return f"{k} ({e[k, 0]}-{e[k, 1]})"

    seen = set()
    for i in range(len(cs)):
        kind = ConstraintKind(int(cs.kind[i]))
        a, b, c = (int(v) for v in cs.members[i])
        want = {
            ConstraintKind.MIN_LENGTH: f"min length actuator {edge(a)}",
            ConstraintKind.MAX_LENGTH: f"max length actuator {edge(a)}",
            ConstraintKind.CLEARANCE: f"clearance actuators {edge(a)} and {edge(b)}",
            ConstraintKind.GROUND: f"ground vertex {a}",
            ConstraintKind.OBSTACLE: f"obstacle {b} actuator {edge(a)}",
            ConstraintKind.ANGLE: f"angle at vertex {a} between actuators {edge(b)} and {edge(c)}",
        }.get(kind)
        if want is not None:
            assert cs.describe(i) == want, (i, kind)
            seen.add(kind)
    assert len(seen) == 6


def test_ground_rows_follow_the_terrain_and_within_is_strict() -> None:
    """GROUND rows are z - h(x, y) of the options' terrain; ``within`` keeps g < within only,
    and ``violated()`` is g < 0 by default (dyadic values: exact in binary)."""
    slope = Slope((0.5, 0.25), 0.125)
    P = np.array([[0.0, 0.0, 0.375], [1.0, 0.0, 0.25], [0.0, 1.0, 1.0]])
    robot = Robot("tri", P, np.array([[0, 1], [1, 2], [0, 2]]), ActuatorLimits(0.1, 5.0, 0.01))
    opts = ConstraintOptions(terrain=slope, clearance=False)
    cs = evaluate_constraints(robot, P, opts)
    rows = cs.of_kind(ConstraintKind.GROUND)
    want = P[:, 2] - slope.height(P[:, :2])  # 0.25, -0.375, 0.625
    np.testing.assert_array_equal(cs.values[rows], want)
    assert cs.violated().tolist() == [int(rows[1])]  # g = -0.375 < 0
    kept = evaluate_constraints(robot, P, opts, within=0.25)  # g = 0.25 is not below 0.25
    g = kept.values[kept.of_kind(ConstraintKind.GROUND)]
    assert g.tolist() == [-0.375]
