"""The independent checker and ``larkit check``: agreement with the constraint layer, planted violations."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import larkit.check as check_mod
from larkit.check import check_trajectory, segment_pair_distance
from larkit.cli import main
from larkit.constraints import ConstraintKind, ConstraintOptions, evaluate_constraints, segment_distance
from larkit.robots import get_robot
from larkit.terrain import Step
from larkit.trajectory import Trajectory, TrajectoryWriter, load_trajectory, save_trajectory


def wobble(name: str, T: int = 6, amp: float = 0.03, seed: int = 0, lift: float = 0.05):
    robot = get_robot(name)
    rng = np.random.default_rng(seed)
    pos = robot.positions[None] + amp * rng.normal(size=(T, *robot.positions.shape))
    pos[..., 2] += lift - robot.positions[:, 2].min()
    return robot, pos


def make_traj(robot, pos, **kw) -> Trajectory:
    lim = robot.limits
    return Trajectory(
        pos,
        robot.edges,
        np.arange(len(pos), dtype=float),
        lim.min_length,
        lim.max_length,
        lim.diameter,
        rate_limit=lim.rate_limit,
        min_angle=lim.min_angle,
        **kw,
    )


def test_own_segment_distance_agrees_with_the_constraint_layer() -> None:
    rng = np.random.default_rng(3)
    p, r = rng.normal(size=(2, 3000, 3))
    q = p + rng.normal(size=(3000, 3))
    w = r + rng.normal(size=(3000, 3))
    w[:500] = r[:500] + 0.7 * (q[:500] - p[:500])  # parallel
    q[500:800] = p[500:800]  # a point
    p[800:1000, 2] = q[800:1000, 2] = r[800:1000, 2] = w[800:1000, 2] = 0  # coplanar, often crossing
    np.testing.assert_allclose(
        segment_pair_distance(p, q, r, w), segment_distance(p, q, r, w).distance, atol=1e-12, rtol=1e-12
    )


@pytest.mark.parametrize("name", ["pyramid34", "octet-2x2x2"])
def test_worst_values_match_the_constraint_layer(name: str) -> None:
    robot, pos = wobble(name)
    robot = robot.with_limits(min_angle=0.3)
    terrain = Step(0.02, 0.5, ramp=0.3)
    report = check_trajectory(make_traj(robot, pos, terrain=json.dumps(terrain.to_spec())))
    names = {
        "min_length": ConstraintKind.MIN_LENGTH,
        "max_length": ConstraintKind.MAX_LENGTH,
        "clearance": ConstraintKind.CLEARANCE,
        "ground": ConstraintKind.GROUND,
        "angle": ConstraintKind.ANGLE,
    }
    per_frame = [evaluate_constraints(robot, x, ConstraintOptions(terrain=terrain)).min_by_kind() for x in pos]
    for cname, kind in names.items():
        values = [mk[kind][0] for mk in per_frame]
        r = report[cname]
        assert r.worst == pytest.approx(min(values), abs=1e-9), cname
        assert r.frame == int(np.argmin(values)), cname
        assert r.ok == (min(values) >= -1e-6)


def test_planted_violations_are_found_where_they_are() -> None:
    robot, pos = wobble("pyramid34", T=8, amp=0.005)
    base = check_trajectory(make_traj(robot, pos))
    assert base.ok, base.format_table()
    e = robot.edges
    # frame 3: stretch actuator 10 beyond max length by moving one end far away (along its axis)
    i, j = e[10]
    u = (pos[3, i] - pos[3, j]) / np.linalg.norm(pos[3, i] - pos[3, j])
    pos[3, i] += u * 2.5
    # frame 5: push vertex 7 under the ground
    pos[5, 7, 2] = -0.01
    rates = np.zeros((8, robot.n_edges))
    rates[6, 4] = -1.5  # faster than 0.87 m/s
    report = check_trajectory(make_traj(robot, pos, length_rates=rates))
    assert not report.ok
    assert report["max_length"].frame == 3 and 10 in report["max_length"].members
    assert report["ground"].frame == 5 and report["ground"].members == (7,)
    assert report["ground"].worst == pytest.approx(-0.01)
    assert report["rate_limit"].frame == 6 and report["rate_limit"].members == (4,)
    assert report["rate_limit"].worst == pytest.approx(0.87 - 1.5)
    assert report["min_length"].ok


def test_clearance_violation_between_crossing_actuators() -> None:
    robot, pos = wobble("pyramid34", T=4, amp=0.0)
    cs = evaluate_constraints(robot, pos[0])
    rows = cs.of_kind(ConstraintKind.CLEARANCE)
    k = rows[np.argmin(cs.values[rows])]
    a, b = cs.members[k, :2]
    # move actuator b's both ends by the vector that brings its closest point onto actuator a
    sd = segment_distance(*(pos[2, v][None] for v in (*robot.edges[a], *robot.edges[b])))
    shift = sd.normal[0] * sd.distance[0]
    pos[2, robot.edges[b]] += shift
    report = check_trajectory(make_traj(robot, pos))
    c = report["clearance"]
    assert not c.ok and c.frame == 2 and c.worst == pytest.approx(-robot.limits.diameter, abs=1e-6)


def test_large_robot_broad_phase_matches_all_pairs(monkeypatch: pytest.MonkeyPatch) -> None:
    robot, pos = wobble("octet-2x2x2", T=3, amp=0.08, seed=5)
    traj = make_traj(robot, pos)
    full = check_trajectory(traj)["clearance"]
    monkeypatch.setattr(check_mod, "_ALL_PAIRS_MAX", 10)
    fast = check_trajectory(traj)["clearance"]
    assert fast.worst == pytest.approx(full.worst, abs=1e-12)
    assert (fast.frame, fast.members, fast.n_violations) == (full.frame, full.members, full.n_violations)
    # and when the nearest pair is far (a sparse robot: the search radius grows several times)
    spread = make_traj(robot, pos * 3.0)
    fast_spread = check_trajectory(spread)["clearance"]
    monkeypatch.undo()
    full_spread = check_trajectory(spread)["clearance"]
    assert fast_spread.worst == pytest.approx(full_spread.worst, abs=1e-12)
    assert fast_spread.members == full_spread.members


def test_angle_violation() -> None:
    robot, pos = wobble("pyramid34", T=3, amp=0.0)
    robot = robot.with_limits(min_angle=1.2)  # wider than many of the lattice's angles
    report = check_trajectory(make_traj(robot, pos))
    a = report["angle"]
    assert not a.ok and a.unit == "rad" and len(a.members) == 3
    v, ea, eb = a.members
    assert v in robot.edges[ea] and v in robot.edges[eb]


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_exit_codes(tmp_path: Path, capsys) -> None:
    robot, pos = wobble("pyramid34", T=5, amp=0.005)
    good = tmp_path / "good.npz"
    with TrajectoryWriter(good, robot, task="locomotion") as w:
        for k, x in enumerate(pos):
            w.append(0.1 * k, x, length_rates=None if k == 0 else np.full(robot.n_edges, 0.1))
    code, out, _ = _run(["check", str(good)], capsys)
    assert code == 0 and "feasible" in out and "rate_limit" in out
    code, out, _ = _run(["check", str(good), "--json"], capsys)
    doc = json.loads(out)
    assert code == 0 and doc["ok"] and {c["name"] for c in doc["constraints"]} >= {"min_length", "clearance", "ground"}
    bad_traj = load_trajectory(good)
    bad_traj.positions[2, 0, 2] = -1.0
    bad = save_trajectory(bad_traj, tmp_path / "bad.npz")
    code, out, _ = _run(["check", str(bad)], capsys)
    assert code == 1 and "VIOLATED" in out and "vertex 0" in out
    code, out, _ = _run(["check", str(bad), "--json"], capsys)
    assert code == 1 and json.loads(out)["ok"] is False
    junk = tmp_path / "junk.npz"
    junk.write_text("not a trajectory")
    code, out, err = _run(["check", str(junk)], capsys)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and str(junk) in err
    code, _, err = _run(["check", str(tmp_path / "missing.npz")], capsys)
    assert code == 2 and "no such file" in err
    code, _, err = _run(["check", str(good), "--atol", "-1"], capsys)
    assert code == 2 and "--atol" in err
