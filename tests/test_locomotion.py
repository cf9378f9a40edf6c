"""The locomotion loop: waypoints reached, feasible trajectories, determinism, resume, faults, CLI."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import start_paused
from larkit.check import check_trajectory
from larkit.cli import main
from larkit.errors import InputError
from larkit.kinematics import lengths
from larkit.locomotion.controller import LocomotionOptions
from larkit.locomotion.paths import WaypointPath, distance_to_polyline
from larkit.locomotion.recovery import HOLD_STEPS, LEVELS, RecoveryState, after_step, attempts
from larkit.locomotion.rundir import FILES, resume_locomotion, run_locomotion
from larkit.robots import get_robot
from larkit.trajectory import load_trajectory

ROBOT = "octet-1x1x1"


def _short_path(offsets=((0.25, 0.0), (0.25, 0.2))):
    def make(com: np.ndarray) -> WaypointPath:
        return WaypointPath("short", com[:2] + np.asarray(offsets, dtype=float), com[:2].copy())

    return make


def _run(tmp: Path, name: str = "run", path=None, **opts) -> tuple[dict, object]:
    robot = get_robot(opts.pop("robot", ROBOT))
    terrain = opts.pop("terrain", None)
    options = LocomotionOptions(**{"speed": 0.1, "max_steps": 200, **opts})
    out = tmp / name
    s = run_locomotion(robot, path or _short_path(), options, out, figures=False, terrain=terrain)
    return s, load_trajectory(out / FILES["trajectory"])


@pytest.fixture(scope="module")
def formation_run(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("loco"))


def test_reaches_each_waypoint_and_is_feasible(formation_run):
    s, traj = formation_run
    assert s["completed"] and s["complete"] and s["stop_reason"] == "completed"
    assert s["waypoints_reached"] == s["waypoints_total"] == 2
    # The CoM passed within the tolerance of each waypoint, in order.
    d = np.hypot(*(traj.com[:, None, :2] - traj.waypoints[None]).transpose(2, 0, 1))
    first = [int(np.argmax(d[:, i] <= 0.02 + 1e-12)) for i in range(2)]
    assert all(d[f, i] <= 0.02 + 1e-12 for i, f in enumerate(first)) and first[0] < first[1]
    # Short run: 0.45 m at 1 cm a step, plus a little.
    assert s["steps"] <= 60
    report = check_trajectory(traj)
    assert report.ok and s["check_ok"] and s["max_constraint_violation"] == 0.0
    # The path error in the summary is the distance of the recorded CoM to the polyline.
    poly = np.vstack([traj.extra["path_start"][None], traj.waypoints])
    assert s["com_path_max_error_m"] == pytest.approx(distance_to_polyline(traj.com[:, :2], poly).max())


def test_contacts_are_held_between_rolls(formation_run):
    _, traj = formation_run
    for k in range(traj.n_frames - 1):
        if traj.rolled[k + 1]:
            continue
        held = traj.contacts[k]
        assert np.array_equal(traj.positions[k + 1][held], traj.positions[k][held])
    # A roll preserves every length; a commanded step changes them by about dt * L_dot.
    for k in np.flatnonzero(traj.rolled):
        step = traj.lengths[k] - traj.lengths[k - 1]
        assert np.all(np.abs(step - 0.1 * traj.length_rates[k - 1]) < 1e-3)


def test_same_inputs_give_a_bit_identical_run(tmp_path, formation_run):
    _, a = formation_run
    _, b = _run(tmp_path)
    for key in ("positions", "time", "length_rates", "contacts", "rolled"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert sorted(a.extra) == sorted(b.extra)
    for key in a.extra:
        assert np.array_equal(a.extra[key], b.extra[key], equal_nan=True), key


def test_resume_equals_uninterrupted(tmp_path, formation_run):
    _, full = formation_run
    # An interrupted run: the same run stopped after 12 steps, its summary marked incomplete.
    s, part = _run(tmp_path, max_steps=12)
    assert s["stop_reason"] == "max_steps" and part.n_frames == 13
    out = tmp_path / "run"
    summary = json.loads((out / FILES["summary"]).read_text())
    summary["complete"] = False  # as an interrupted run leaves it
    (out / FILES["summary"]).write_text(json.dumps(summary))
    run = json.loads((out / FILES["run"]).read_text())
    run["options"]["max_steps"] = 200
    (out / FILES["run"]).write_text(json.dumps(run))
    resumed = resume_locomotion(out, figures=False)
    assert resumed["completed"] and resumed["steps"] == full.n_frames - 1
    traj = load_trajectory(out / FILES["trajectory"])
    for key in ("positions", "time", "length_rates", "contacts", "rolled"):
        assert np.array_equal(getattr(traj, key), getattr(full, key)), key
    # A finished run is left as it is.
    assert resume_locomotion(out, figures=False) == json.loads((out / FILES["summary"]).read_text())


def test_no_recovery_stops_with_where_and_why(tmp_path):
    # Far beyond what the actuators allow in one go: the CoM cannot be moved at this speed
    # within the rate limit, so the first step is infeasible.
    s, traj = _run(tmp_path, speed=50.0, dt=0.1, recovery=False)
    assert not s["completed"] and s["stop_reason"] == "infeasible"
    st = s["stop"]
    assert st["time"] == 0.0 and len(st["com"]) == 3 and st["why"] and isinstance(st["constraints"], list)
    assert traj.n_frames == 1 and check_trajectory(traj).ok


def test_locked_actuator_keeps_its_length(tmp_path, formation_run):
    k = int(np.argmax(np.abs(formation_run[1].length_rates[0])))  # the busiest actuator without a fault
    s, traj = _run(tmp_path, fail_actuator=k, fail_time=0.2)
    assert s["completed"] and s["fault"] == {"actuator": k, "time": 0.2}
    after = traj.time >= 0.2 - 1e-12
    L = traj.lengths[after, k]
    # R_k x_dot = (L* - L) / dt cancels the length change to first order; what is left is
    # the second-order term of a linear step, 0 <= L' - L* <= |delta_perp|^2 / (2 a) with
    # a = L + u . delta the new length along the old direction; the feedback keeps it from
    # accumulating.
    i, j = traj.edges[k]
    idx = np.flatnonzero(after)
    for a, b in itertools.pairwise(idx):
        if traj.rolled[b]:
            continue
        d = traj.positions[a, i] - traj.positions[a, j]
        delta = (traj.positions[b, i] - traj.positions[b, j]) - d
        along = np.linalg.norm(d) + delta @ d / np.linalg.norm(d)
        perp = delta - (delta @ d) / (d @ d) * d
        assert -1e-12 <= traj.lengths[b, k] - L[0] <= perp @ perp / (2 * along) + 1e-12
    before = traj.lengths[~after, k]
    assert np.ptp(before) > 1e-3  # the actuator did move before it failed
    # The locked actuator's command is the feedback alone.
    expected = (L[0] - L[:-1]) / np.diff(traj.time[after])
    assert np.allclose(traj.length_rates[after][:-1, k], expected, rtol=0, atol=1e-9)
    assert check_trajectory(traj).ok


def test_recovery_ladder():
    s = RecoveryState()
    assert attempts(s, False) == LEVELS[:1] and attempts(s, True) == LEVELS
    s = after_step(s, LEVELS[2])
    assert (s.level, s.left, s.events) == (2, HOLD_STEPS[2], 1)
    assert attempts(s, True)[0] is LEVELS[2]
    for _ in range(HOLD_STEPS[2]):
        s = after_step(s, LEVELS[2])
    assert s.level == 1 and s.events == 1
    for _ in range(HOLD_STEPS[1]):
        s = after_step(s, LEVELS[1])
    assert s == RecoveryState(0, 0, 1)


def test_options_are_checked():
    robot = get_robot(ROBOT)
    for bad, pattern in (
        ({"dt": 0.0}, "--dt"),
        ({"speed": -1.0}, "--speed"),
        ({"cost": "fast"}, "--cost"),
        ({"max_steps": 0}, "--max-steps"),
        ({"fail_actuator": 99}, "--fail-actuator"),
        # values a damaged run.json can hold (found by test_fuzz_rundir: a TypeError before)
        ({"fail_actuator": 0.5}, "--fail-actuator: must be an actuator index, got 0.5"),
        ({"fail_actuator": [1]}, "--fail-actuator: must be an actuator index"),
        ({"fail_actuator": True}, "--fail-actuator: must be an actuator index"),
        ({"fail_actuator": 1, "fail_time": "2"}, "the failure time must be seconds, got '2'"),
        ({"min_sigma": "0.1"}, "--min-sigma: must be a positive number"),
    ):
        with pytest.raises(InputError, match=pattern):
            LocomotionOptions(**bad).check(robot)


@pytest.mark.parametrize(
    ("argv", "pattern"),
    [
        (["--dt", "0"], "--dt: must be a positive number"),
        (["--speed", "nan"], "--speed"),
        (["--terrain", "hill"], "--terrain 'hill'"),
        (["--terrain", "slope:80"], "slope angle"),
        (["--fail-actuator", "x@1"], "--fail-actuator 'x@1'"),
        (["--path", "nowhere.csv"], "nowhere.csv: no such file"),
    ],
)
def test_cli_bad_options_one_line_exit_2(capsys, argv, pattern):
    assert main(["locomote", ROBOT, *argv]) == 2
    err = capsys.readouterr().err
    assert pattern in err and err.count("\n") == 1


def test_cli_run_and_resume_flags(tmp_path, capsys):
    f = tmp_path / "w.csv"
    f.write_text("x,y\n0.9,0.4\n")
    out = tmp_path / "cli"
    rc = main(["locomote", ROBOT, "--path", str(f), "--speed", "0.1", "--out", str(out), "--quiet"])
    assert rc == 0
    s = json.loads((out / FILES["summary"]).read_text())
    assert s["completed"] and s["path"] == str(f)
    assert {FILES[k] for k in ("com_path", "constraints", "snapshots")} <= {p.name for p in out.iterdir()}
    assert main(["locomote", "--resume", str(out), "--cost", "sparse"]) == 2
    assert "--cost cannot be given" in capsys.readouterr().err
    assert main(["locomote", "--resume", str(tmp_path)]) == 2


def test_sigterm_leaves_a_readable_run_that_resumes_to_the_same_end(tmp_path):
    """End a real run with SIGTERM, then resume it: same trajectory as an uninterrupted run."""
    args = [sys.executable, "-m", "larkit", "locomote", "pyramid34", "--max-steps", "60", "--quiet"]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    ref = tmp_path / "ref"
    subprocess.run([*args, "--out", str(ref)], env=env, check=False, timeout=300)
    killed = tmp_path / "killed"
    summary = killed / FILES["summary"]
    # The run pauses after its 6th frame until signalled: no race with the machine's speed.
    proc = start_paused([*args, "--out", str(killed)], tmp_path / "paused", 6, env=env)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 130
    s = json.loads(summary.read_text())
    assert s["complete"] is False and s["stop_reason"] == "interrupted"
    part = load_trajectory(killed / FILES["trajectory"])
    assert not part.complete and part.n_frames == 6
    assert check_trajectory(part).ok
    assert main(["locomote", "--resume", str(killed), "--quiet"]) in (0, 1)
    a, b = load_trajectory(ref / FILES["trajectory"]), load_trajectory(killed / FILES["trajectory"])
    assert b.complete and a.n_frames == b.n_frames
    for key in ("positions", "time", "length_rates", "contacts", "rolled"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert json.loads(summary.read_text())["complete"] is True


def test_nominal_lengths_are_the_robots(formation_run):
    _, traj = formation_run
    robot = get_robot(ROBOT)
    assert np.allclose(traj.lengths[0], lengths(robot.positions, robot.edges), atol=1e-9)


@pytest.mark.parametrize(("spec", "dx"), [("slope:5", 1.0), ("step:0.2", 2.0)])
def test_locomotion_on_a_slope_and_onto_a_step(tmp_path, spec, dx):
    from larkit.cli.cmd_locomote import parse_terrain
    from larkit.locomotion.contacts import height_above_ground

    robot = get_robot(ROBOT)
    terrain = parse_terrain(spec, robot.positions)
    s, traj = _run(tmp_path, path=_short_path(((dx, 0.0),)), terrain=terrain, max_steps=400)
    assert s["completed"] and s["rolls"] >= 1 and s["check_ok"]
    assert traj.terrain is not None and json.loads(traj.terrain)["type"] == spec.split(":")[0]
    for k in range(traj.n_frames):  # every recorded contact is on the terrain, nothing below it
        h = height_above_ground(traj.positions[k], terrain)
        assert h.min() >= 0.0 and np.all(h[traj.contacts[k]] <= 1e-6)
    if spec.startswith("step"):
        # It climbed: the last frame stands on top of the step.
        last = traj.positions[-1][traj.contacts[-1]]
        assert np.all(last[:, 0] > terrain.position + terrain.ramp / 2)
        assert np.allclose(last[:, 2], 0.2, atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("cost", ["formation", "min-rate", "sparse"])
def test_pyramid34_completes_the_s_with_recovery(tmp_path, cost):
    from larkit.locomotion.paths import resolve_path

    robot = get_robot("pyramid34")
    options = LocomotionOptions(cost=cost, speed=0.2, dt=0.1)
    s = run_locomotion(robot, lambda c: resolve_path("s-curve", c), options, tmp_path, figures=False)
    assert s["completed"] and s["waypoints_reached"] == 5 and s["check_ok"]
    assert s["rolls"] > 5  # it travels by rolling


@pytest.mark.slow
def test_pyramid34_completes_the_s_with_formation_without_recovery_as_in_the_paper(tmp_path):
    from larkit.locomotion.paths import resolve_path

    robot = get_robot("pyramid34")
    options = LocomotionOptions(cost="formation", speed=0.2, dt=0.1, recovery=False)
    s = run_locomotion(robot, lambda c: resolve_path("s-curve", c), options, tmp_path, figures=False)
    assert s["completed"] and s["recoveries"] == 0 and s["check_ok"]


@pytest.mark.slow
def test_pyramid34_min_rate_without_recovery_gets_stuck_as_in_the_paper(tmp_path):
    from larkit.locomotion.paths import resolve_path

    robot = get_robot("pyramid34")
    options = LocomotionOptions(cost="min-rate", speed=0.2, dt=0.1, recovery=False)
    s = run_locomotion(robot, lambda c: resolve_path("s-curve", c), options, tmp_path, figures=False)
    assert not s["completed"] and s["stop_reason"] == "infeasible" and s["check_ok"]
    assert s["stop"]["constraints"]


def test_recovery_slows_down_where_the_paper_would_stop(tmp_path):
    # At 3 m/s the first step needs actuator rates above the 0.87 m/s limit; slower
    # (a recovery level) it does not.
    path = _short_path(((0.6, 0.0),))
    paper, _ = _run(tmp_path, "paper", path=path, speed=3.0, recovery=False)
    assert paper["stop_reason"] == "infeasible" and "rate limit" in paper["stop"]["why"]
    s, traj = _run(tmp_path, "recovered", path=path, speed=3.0)
    assert s["completed"] and s["recoveries"] >= 1 and s["recovery_steps"] >= 1
    levels = traj.extra["step_level"]
    assert levels[0] == -1 and levels[1] >= 1  # the very first step needed a recovery
    assert check_trajectory(traj).ok


def test_min_sigma_is_kept_and_recorded(tmp_path):
    s, traj = _run(tmp_path, min_sigma=0.05)
    sig = traj.extra["sigma_min"]
    assert sig.shape == (traj.n_frames,) and np.all(np.isfinite(sig))
    assert s["sigma_min_lowest"] == pytest.approx(sig.min()) and sig.min() >= 0.05 - 1e-6
    assert s["completed"] and s["check_ok"]


def test_interrupt_while_closing_is_marked_and_resume_finishes(tmp_path, monkeypatch):
    """A signal after the last step (during the figures) still leaves an incomplete summary
    that --resume completes."""
    import larkit.locomotion.rundir as rundir

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    robot = get_robot(ROBOT)
    path = WaypointPath("one", np.array([[0.9, 0.4]]), np.zeros(2))
    out = tmp_path / "run"
    monkeypatch.setattr(rundir, "_figures", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_locomotion(robot, path, LocomotionOptions(speed=0.1), out)
    s = json.loads((out / FILES["summary"]).read_text())
    assert s["complete"] is False and s["stop_reason"] == "interrupted"
    monkeypatch.undo()
    done = resume_locomotion(out)
    assert done["complete"] is True and done["completed"] is True


def test_interrupted_between_a_step_and_its_roll_resumes_to_the_same_run(tmp_path, monkeypatch):
    """A run stopped right after a step's frame, before its roll frame, records the owed roll first."""
    import larkit.runio as runio
    from larkit.locomotion.paths import resolve_path

    robot = get_robot("pyramid34")
    opts = LocomotionOptions(max_steps=72)
    ref = run_locomotion(robot, lambda c: resolve_path("s-curve", c), opts, tmp_path / "ref", figures=False)
    full = load_trajectory(tmp_path / "ref" / FILES["trajectory"])
    k = int(np.flatnonzero(full.rolled)[0])  # the first roll frame; frame k - 1 is its step's end
    assert ref["rolls"] >= 1 and not full.rolled[k - 1]

    def interrupt(path):
        raise KeyboardInterrupt("test: between the step and its roll")

    monkeypatch.setenv("LARKIT_TEST_PAUSE_AT", str(k))  # after k frames: 0 .. k-1
    monkeypatch.setattr(runio, "_paused_once", False)
    monkeypatch.setattr("larkit.trajectory.pause_hook_wait", interrupt)
    with pytest.raises(KeyboardInterrupt):
        run_locomotion(robot, lambda c: resolve_path("s-curve", c), opts, tmp_path / "cut", figures=False)
    part = load_trajectory(tmp_path / "cut" / FILES["trajectory"])
    assert part.n_frames == k and not part.rolled[-1]
    monkeypatch.delenv("LARKIT_TEST_PAUSE_AT")
    resume_locomotion(tmp_path / "cut", figures=False)
    done = load_trajectory(tmp_path / "cut" / FILES["trajectory"])
    assert done.n_frames == full.n_frames
    for key in ("positions", "time", "length_rates", "contacts", "rolled"):
        assert np.array_equal(getattr(done, key), getattr(full, key)), key
