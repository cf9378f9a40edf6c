"""The public API in memory (issue 13 item 1): larkit.locomote / morph / resume, Run, frames, exports."""

from __future__ import annotations

import inspect
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import larkit
from larkit.cli import build_parser, main

LOCO = {"max_steps": 4}
MORPH = {"target": "cube", "iterations": 3, "points": 80}


def _arrays(traj: larkit.Trajectory, tmp: Path, name: str) -> dict[str, np.ndarray]:
    path = larkit.save_trajectory(traj, tmp / f"{name}.npz")
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _same_bits(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert sorted(a) == sorted(b)
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
        assert a[k].tobytes() == b[k].tobytes(), k


@pytest.fixture(scope="module")
def loco_run() -> larkit.Run:
    return larkit.locomote("octet-1x1x1", **LOCO)


@pytest.fixture(scope="module")
def morph_run() -> larkit.Run:
    return larkit.morph("octahedron", **MORPH)


def test_import_larkit_is_light() -> None:
    code = (
        "import sys, larkit; heavy = ['scipy', 'matplotlib', 'mujoco', 'viser', 'dask', 'numba', 'tqdm', "
        "'larkit.step', 'larkit.api', 'larkit.trajectory', 'larkit.check']; "
        "print([m for m in heavy if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_in_memory_runs_write_draw_and_print_nothing(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    run = larkit.locomote("octet-1x1x1", **LOCO)
    m = larkit.morph("octahedron", **MORPH)
    assert list(tmp_path.iterdir()) == []
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""
    assert "matplotlib.pyplot" not in sys.modules or not __import__("matplotlib.pyplot").pyplot.get_fignums()
    assert run.out is None and m.out is None


def test_a_run_holds_the_trajectory_and_the_summary(loco_run: larkit.Run, morph_run: larkit.Run) -> None:
    assert isinstance(loco_run.trajectory, larkit.Trajectory) and loco_run.trajectory.complete
    assert loco_run.summary["steps"] == loco_run.trajectory.n_frames - 1 == 4
    assert loco_run.summary["stop_reason"] == "max_steps" and not loco_run.ok
    assert morph_run.summary["iterations"] == morph_run.trajectory.n_frames - 1 == 3
    for run in (loco_run, morph_run):
        assert run.summary["complete"] is True
        # the one worst-constraint computation of the driver, for every task
        assert {"max_constraint_violation", "check_ok", "worst_constraint", "check_time_s"} <= set(run.summary)
        assert run.summary["check_ok"] == larkit.check(run.trajectory).ok


@pytest.mark.parametrize("task", ["locomote", "morph"])
def test_api_equals_the_cli_folder_bit_for_bit(task: str, tmp_path: Path, loco_run, morph_run) -> None:
    run = loco_run if task == "locomote" else morph_run
    robot = "octet-1x1x1" if task == "locomote" else "octahedron"
    args = ["--max-steps", "4"] if task == "locomote" else ["--target", "cube", "--iterations", "3", "--points", "80"]
    cli = tmp_path / "cli"
    figures = ["--no-figures"] if task == "morph" else []
    assert main([task, robot, *args, "--out", str(cli), "--quiet", *figures]) in (0, 1)
    saved = run.save(tmp_path / "api")
    with np.load(cli / "trajectory.npz") as z:
        _same_bits({k: z[k] for k in z.files}, _arrays(run.trajectory, tmp_path, "mem"))
    with np.load(cli / "trajectory.npz") as a, np.load(saved / "trajectory.npz") as b:
        _same_bits({k: a[k] for k in a.files}, {k: b[k] for k in b.files})
    assert json.loads((cli / "run.json").read_text()) == json.loads((saved / "run.json").read_text()) == run.run
    cli_summary = json.loads((cli / "summary.json").read_text())
    api_summary = json.loads((saved / "summary.json").read_text())
    assert set(api_summary) <= set(cli_summary) and set(cli_summary) - set(api_summary) <= {"figures_time_s"}
    timing = {"wall_time_s", "step_time_median_ms", "check_time_s", "figures_time_s"}
    assert {k: v for k, v in api_summary.items() if k not in timing} == {
        k: v for k, v in cli_summary.items() if k not in timing
    }
    assert not any(p.suffix == ".png" for p in saved.iterdir())  # figures only when asked


def test_save_draws_the_figures_when_asked(tmp_path: Path, morph_run: larkit.Run) -> None:
    saved = morph_run.save(tmp_path / "f", figures=True)
    assert (saved / "fig7_snapshots.png").stat().st_size > 0 and (saved / "morph_history.png").is_file()


def test_frames_generators_give_the_runs_frames(loco_run: larkit.Run, morph_run: larkit.Run) -> None:
    for gen, run in (
        (larkit.locomotion.frames("octet-1x1x1", **LOCO), loco_run),
        (larkit.morphing.frames("octahedron", **MORPH), morph_run),
    ):
        frames = []
        while True:
            try:
                frames.append(next(gen))
            except StopIteration as end:
                stop = end.value
                break
        assert stop.reason == run.summary["stop_reason"]
        pos = np.stack([f.positions for f in frames])
        assert pos.tobytes() == run.trajectory.positions.tobytes()
        assert [f.rolled for f in frames] == run.trajectory.rolled.tolist()
        for key, value in frames[-1].records.items():
            assert np.asarray(value).tobytes() == run.trajectory.extra[key][-1].tobytes(), key


def test_robot_may_be_a_robot_a_name_or_a_file(tmp_path: Path, loco_run: larkit.Run) -> None:
    robot = larkit.get_robot("octet-1x1x1")
    path = larkit.save_robot(robot, tmp_path / "r.json")
    for given in (robot, str(path), path):
        run = larkit.locomote(given, **LOCO, check=False)
        assert run.trajectory.positions.tobytes() == loco_run.trajectory.positions.tobytes()


def test_own_waypoints_and_own_point_cloud() -> None:
    run = larkit.locomote("octet-1x1x1", path=[[0.3, 0.0]], max_steps=200, speed=0.1, check=False)
    assert run.summary["completed"] and run.summary["waypoints_total"] == 1
    assert np.hypot(*(run.trajectory.com[-1, :2] - [0.3, 0.0])) <= 0.02 + 1e-12
    rng = np.random.default_rng(3)
    cloud = rng.normal(size=(200, 3))
    m = larkit.morph("octahedron", target=cloud, iterations=3, check=False)
    assert m.summary["target"] == "points" and m.summary["n_target_points"] == 200


def test_every_cli_option_is_a_keyword() -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    # --simulate composes two API calls (larkit.locomote, then larkit.sim.simulate on its trajectory).
    renamed = {
        "no_recovery": "recovery",
        "quiet": "progress",
        "no_figures": "figures",
        "resume": None,
        "simulate": None,
    }
    for command, func in (("locomote", larkit.locomote), ("morph", larkit.morph)):
        params = set(inspect.signature(func).parameters)
        dests = {a.dest for a in sub.choices[command]._actions} - {"help", "robot"}  # type: ignore[attr-defined]
        for dest in dests:
            name = renamed.get(dest, dest)
            if name is not None:
                assert name in params, (command, dest)
    assert "kind" in inspect.signature(larkit.resume).parameters


def test_bad_requests_are_input_errors() -> None:
    with pytest.raises(larkit.InputError, match="--cost"):
        larkit.locomote("octet-1x1x1", cost="fastest")
    with pytest.raises(larkit.InputError, match="waypoints must be a finite"):
        larkit.locomote("octet-1x1x1", path=[[np.nan, 0.0]])
    with pytest.raises(larkit.InputError, match="point cloud"):
        larkit.morph("octahedron", target=np.zeros((3, 3)))
    with pytest.raises(larkit.InputError, match="--descent"):
        larkit.morph("octahedron", target="cube", descent="steepest")
    with pytest.raises(larkit.InputError, match="not an option of a morph"):
        larkit.morph("octahedron", target="cube", colour="red")
    with pytest.raises(larkit.InputError, match="robot"):
        larkit.locomote(42)  # type: ignore[arg-type]
    with pytest.raises(larkit.InputError, match="a file, not a folder"):
        larkit.locomote("octet-1x1x1", max_steps=1, out=Path(__file__))


def test_top_level_exports() -> None:
    from larkit.check import CheckReport

    for name in larkit.__all__:
        assert getattr(larkit, name) is not None, name
    assert larkit.objectives.MinRate and larkit.analyse and larkit.next_config and larkit.ActuatorLimits
    assert issubclass(larkit.RobotFileError, larkit.LarkitError)
    traj = larkit.locomote("octet-1x1x1", max_steps=1, check=False).trajectory
    assert isinstance(larkit.check(traj), CheckReport)  # the module is callable, imported or not


def test_a_folder_run_resumes_and_a_finished_one_is_left_as_is(tmp_path: Path) -> None:
    out = tmp_path / "m"
    run = larkit.morph("octahedron", **MORPH, out=out, figures=False)
    stamp = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.iterdir()}
    again = larkit.resume(out)
    assert again.summary == run.summary == json.loads((out / "summary.json").read_text())
    assert {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.iterdir()} == stamp
    assert os.path.samefile(again.out, out)  # type: ignore[arg-type]


def test_one_way_of_cleaning_old_files(tmp_path: Path) -> None:
    # a folder that held a locomotion run, reused for a morph: nothing of the old run may pass for the new one
    out = tmp_path / "r"
    out.mkdir()
    for name in ("fig3_snapshots.png", "fig4_com_path.png", "fig7_snapshots.png", "summary.json", "run.json"):
        (out / name).write_text("old")
    larkit.morph("octahedron", **MORPH, out=out, figures=False, check=False)
    assert sorted(p.name for p in out.iterdir()) == ["run.json", "summary.json", "trajectory.npz"]


def test_task_loops_import_no_file_io_no_plotting_no_checker() -> None:
    import ast

    src = Path(__file__).parent.parent / "src" / "larkit"
    loops = [
        "locomotion/loop.py",
        "locomotion/controller.py",
        "locomotion/rolling.py",
        "locomotion/recovery.py",
        "morphing/morph.py",
        "frames.py",
    ]
    forbidden = ("trajectory", "runio", "rundir", "plotting", "render", "viewer", "export", "check", "report")
    for rel in loops:
        tree = ast.parse((src / rel).read_text())
        names = [
            (n.module or "") if isinstance(n, ast.ImportFrom) else a.name
            for n in ast.walk(tree)
            if isinstance(n, (ast.Import, ast.ImportFrom))
            for a in n.names
        ]
        bad = [m for m in names if m.split(".")[-1] in forbidden or "matplotlib" in m]
        assert not bad, (rel, bad)
