"""The morph loop: stays put on its own surface, feasible, deterministic, resumable, CLI."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from larkit.check import check_trajectory
from larkit.cli import main
from larkit.errors import InputError
from larkit.morphing.metrics import surface_samples
from larkit.morphing.morph import Morpher, MorphOptions, run_loop
from larkit.morphing.outer_mesh import outer_mesh
from larkit.morphing.placement import align_target
from larkit.morphing.rundir import resume_morph, run_morph
from larkit.morphing.targets import load_target, place_target
from larkit.robots import get_robot
from larkit.tolerances import TOL
from larkit.trajectory import TrajectoryWriter, load_trajectory

FAST = {"n_points": 300, "figures": False}


def _loop(robot, q, faces, options, path):  # type: ignore[no-untyped-def]
    mo = Morpher(robot, q, faces, options)
    w = TrajectoryWriter(path, robot, task="morph", static={"target_points": q, "faces": faces}, flush_every_s=1e18)
    ev = mo.evaluate(robot.positions, 0)
    w.append(0.0, robot.positions, **mo.record(ev, 0))
    stop = run_loop(mo, w, energies=[ev.terms.total])
    return stop, w.close()


def test_target_on_its_own_surface_stays_put(tmp_path: Path) -> None:
    # lifted by the step's margin, no constraint needs to push: the robot must not move
    base = get_robot("pyramid34")
    robot = base.with_positions(base.positions + np.array([0.0, 0.0, 2 * TOL.step_margin]))
    mesh = outer_mesh(robot.positions)
    q = surface_samples(robot.positions, mesh.faces, 600)
    stop, tr = _loop(robot, q, mesh.faces, MorphOptions(iterations=25, kappa=0.0), tmp_path / "t.npz")
    assert np.abs(tr.positions - robot.positions[None]).max() < 1e-9
    assert stop.reason == "converged"
    assert tr.extra["energy"].max() < 1e-20
    assert check_trajectory(tr).ok


def test_on_the_ground_it_moves_only_by_the_step_margin(tmp_path: Path) -> None:
    # vertices at z = 0 are lifted to the margin the step keeps from every bound
    # (TOL.step_margin), and the morph then holds the rest of the shape
    robot = get_robot("pyramid34")
    mesh = outer_mesh(robot.positions)
    q = surface_samples(robot.positions, mesh.faces, 600)
    stop, tr = _loop(robot, q, mesh.faces, MorphOptions(iterations=25, kappa=0.0), tmp_path / "t.npz")
    assert np.abs(tr.positions - robot.positions[None]).max() <= 1.01 * TOL.step_margin
    assert stop.reason == "converged"
    assert check_trajectory(tr).ok


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files if k != "complete"}


def test_morph_is_feasible_decreases_energy_and_is_deterministic(tmp_path: Path) -> None:
    robot = get_robot("pyramid34")
    opts = MorphOptions(iterations=15)
    s1 = run_morph(robot, "cube", opts, tmp_path / "a", **FAST)  # type: ignore[arg-type]
    run_morph(robot, "cube", opts, tmp_path / "b", **FAST)  # type: ignore[arg-type]
    assert s1["complete"] and s1["check_ok"] and s1["max_constraint_violation"] <= 1e-6
    assert s1["iterations"] == 15 and s1["stop_reason"] == "iteration_limit"
    assert s1["energy_final"] < 0.5 * s1["energy_initial"]
    assert s1["chamfer_distance"] < s1["chamfer_initial"]
    a, b = _arrays(tmp_path / "a" / "trajectory.npz"), _arrays(tmp_path / "b" / "trajectory.npz")
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k  # bit for bit
    tr = load_trajectory(tmp_path / "a" / "trajectory.npz")
    assert tr.task == "morph" and tr.target_points.shape == (300, 3) and tr.faces.shape[1] == 3
    assert tr.n_frames == 16 and np.all(np.isfinite(tr.extra["chamfer"]))


def test_interrupted_then_resumed_equals_uninterrupted(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    robot = get_robot("pyramid34")
    opts = MorphOptions(iterations=12)
    run_morph(robot, "l-shape", opts, tmp_path / "full", **FAST)  # type: ignore[arg-type]
    real_step = Morpher.step
    calls = {"n": 0}

    def flaky(self, positions, ev):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] == 6:
            raise KeyboardInterrupt
        return real_step(self, positions, ev)

    monkeypatch.setattr(Morpher, "step", flaky)
    with pytest.raises(KeyboardInterrupt):
        run_morph(robot, "l-shape", opts, tmp_path / "cut", **FAST)  # type: ignore[arg-type]
    monkeypatch.setattr(Morpher, "step", real_step)
    summary = json.loads((tmp_path / "cut" / "summary.json").read_text())
    assert summary["complete"] is False and summary["stop_reason"] == "interrupted"
    part = load_trajectory(tmp_path / "cut" / "trajectory.npz")
    assert part.n_frames == 6 and not part.complete
    assert check_trajectory(part).ok
    done = resume_morph(tmp_path / "cut", figures=False)
    assert done["complete"] and done["iterations"] == 12
    a, b = _arrays(tmp_path / "full" / "trajectory.npz"), _arrays(tmp_path / "cut" / "trajectory.npz")
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_sigterm_leaves_a_readable_run_that_resumes_to_the_same_result(tmp_path: Path) -> None:
    """End a real ``larkit morph`` process with SIGTERM, then resume it."""
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "larkit", "morph", "pyramid34", "--target", "cube", "--points", "200"]
    cmd += ["--iterations", "100", "--no-figures", "--quiet", "--out", str(out)]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                if load_trajectory(out / "trajectory.npz").n_frames >= 2:
                    break
            except (InputError, OSError):
                pass
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before it could be interrupted"
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert rc == 130
    assert proc.stderr is not None and "Traceback" not in proc.stderr.read()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["stop_reason"] == "interrupted"
    part = load_trajectory(out / "trajectory.npz")
    assert 2 <= part.n_frames < 101 and check_trajectory(part).ok
    assert main(["morph", "--resume", str(out), "--quiet", "--no-figures"]) == 0
    ref = tmp_path / "ref"
    run_morph(get_robot("pyramid34"), "cube", MorphOptions(iterations=100), ref, n_points=200, figures=False)
    a, b = _arrays(ref / "trajectory.npz"), _arrays(out / "trajectory.npz")
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_cli_writes_the_run_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    rc = main(["morph", "pyramid34", "--target", "cube", "--iterations", "3", "--points", "100", "--out", str(out)])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    for key in ("chamfer_distance", "hausdorff_distance", "iterations", "converged", "max_constraint_violation"):
        assert key in s
    assert s["wall_time_s"] > 0 and s["complete"] is True
    assert (out / "fig7_snapshots.png").stat().st_size > 0 and (out / "morph_history.png").stat().st_size > 0
    assert "Chamfer" in capsys.readouterr().out
    out2 = tmp_path / "run2"
    argv = ["morph", "pyramid34", "--target", "l-shape", "--placement", "aligned", "--descent", "scaled"]
    assert main([*argv, "--iterations", "2", "--points", "100", "--no-figures", "--quiet", "--out", str(out2)]) == 0
    s2 = json.loads((out2 / "summary.json").read_text())
    assert s2["options"]["scaled"] is True and s2["placement"] == "aligned" and s2["check_ok"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["pyramid34", "--target", "nowhere.ply"], "nowhere.ply"),
        (["pyramid34", "--target", "sphere"], "sphere"),
        (["pyramid34"], "--target"),
        (["pyramid34", "--target", "cube", "--iterations", "-3"], "--iterations"),
        (["pyramid34", "--target", "cube", "--dt", "0"], "--dt"),
        (["pyramid34", "--target", "cube", "--kappa", "nan"], "--kappa"),
        (["pyramid34", "--target", "cube", "--scale", "-1"], "--scale"),
        (["pyramid34", "--target", "cube", "--points", "2"], "--points"),
        (["--resume", "/nonexistent/run"], "--resume"),
        (["pyramid34", "--resume", "/tmp"], "--resume"),
        (["no-such-robot", "--target", "cube"], "no-such-robot"),
    ],
)
def test_cli_bad_input_is_one_line_and_status_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(["morph", *argv, "--out", str(tmp_path / "x")] if "--resume" not in argv else ["morph", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_bad_target_file_through_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "t.xyz"
    bad.write_text("1 2 3\n4 nan 6\n7 8 9\n1 1 1\n")
    assert main(["morph", "pyramid34", "--target", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert f"{bad}: point 1 coordinate y is not finite" in capsys.readouterr().err


def test_options_are_checked_and_kappa_anneals() -> None:
    with pytest.raises(InputError, match="--gain"):
        MorphOptions(gain=2.5).check()
    with pytest.raises(InputError, match="--window"):
        MorphOptions(window=0).check()
    o = MorphOptions(kappa=1.0, kappa_final=0.01, anneal_iterations=10)
    assert o.kappa_at(0) == 1.0 and o.kappa_at(10) == pytest.approx(0.01) and o.kappa_at(50) == pytest.approx(0.01)
    assert o.kappa_at(5) == pytest.approx(0.1)
    assert MorphOptions.from_dict(o.to_dict()) == o


def test_aligned_placement_recovers_a_known_similarity() -> None:
    robot = get_robot("pyramid34")
    mesh = outer_mesh(robot.positions)
    # 1,000 samples: the same points as align_target's own robot-surface sample, so the
    # known similarity is the exact optimum (other counts differ by the sample spacing)
    q = surface_samples(robot.positions, mesh.faces, 1000)
    c, s = np.cos(0.3), np.sin(0.3)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    moved = (q @ R.T) * 1.3 + [5.0, 2.0, 0.0]
    placed, sim = align_target(moved, robot.positions, mesh.faces)
    assert sim.scale * 1.3 == pytest.approx(1.0, rel=1e-9)
    assert sim.yaw == pytest.approx(-0.3, abs=1e-9)
    assert np.abs(placed - q).max() < 1e-9
    assert placed[:, 2].min() == pytest.approx(0.0, abs=1e-12)


def test_aligned_placement_brings_the_target_closer() -> None:
    robot = get_robot("pyramid34")
    mesh = outer_mesh(robot.positions)
    from larkit.morphing.metrics import shape_distances

    for name in ("cube", "l-shape"):
        q = place_target(load_target(name, n_points=400), robot.positions)
        placed, _ = align_target(q, robot.positions, mesh.faces)
        before = shape_distances(q, robot.positions, mesh.faces).chamfer
        after = shape_distances(placed, robot.positions, mesh.faces).chamfer
        assert after < 0.8 * before, name


@pytest.mark.slow
@pytest.mark.parametrize("target", ["cube", "l-shape"])
@pytest.mark.parametrize("placement", ["paper", "aligned"])
def test_paper_morphs_run_feasibly(tmp_path: Path, target: str, placement: str) -> None:
    s = run_morph(get_robot("pyramid34"), target, MorphOptions(), tmp_path / "r", placement=placement, figures=False)
    assert s["complete"] and s["check_ok"]
    assert s["chamfer_distance"] < 0.5 * s["chamfer_initial"]


def test_the_sigterm_handler_is_restored_after_a_run(tmp_path: Path) -> None:
    before = signal.getsignal(signal.SIGTERM)
    run_morph(get_robot("pyramid34"), "cube", MorphOptions(iterations=1), tmp_path, n_points=50, figures=False)
    assert signal.getsignal(signal.SIGTERM) is before


def test_interrupt_while_closing_is_marked_and_resume_finishes(tmp_path, monkeypatch):
    """A signal after the last iteration (during the figures) leaves an incomplete summary
    that --resume completes."""
    import larkit.outputs.figures as plotting
    from larkit.morphing.morph import MorphOptions
    from larkit.morphing.rundir import resume_morph, run_morph

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    out = tmp_path / "run"
    monkeypatch.setattr(plotting, "plot_snapshots", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_morph(get_robot("octahedron"), "cube", MorphOptions(iterations=3), out, n_points=200)
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and s["stop_reason"] == "interrupted"
    monkeypatch.undo()
    done = resume_morph(out)
    assert done["complete"] is True and done["iterations"] == 3
