"""``larkit forces`` (issue 15 item 3): files, summary keys, exit status, --robot."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from larkit.cli import main
from larkit.robot_io import save_robot
from larkit.statics import solve_statics
from larkit.trajectory import TrajectoryWriter
from test_statics import _tripod


def _apex_walk(tmp_path: Path, robot, name: str = "t.npz", **static) -> Path:
    """The tripod's apex moving across its base: 6 frames, feet on the ground."""
    path = tmp_path / name
    with TrajectoryWriter(path, robot, task="morph", static=static) as w:
        for k, x in enumerate(np.linspace(-0.3, 0.3, 6)):
            pos = robot.positions.copy()
            pos[3, 0] = x
            w.append(0.1 * k, pos, contacts=np.array([True, True, True, False]))
    return path


def test_within_limits(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    robot = _tripod()
    path = _apex_walk(tmp_path, robot)
    assert main(["forces", str(path), "--out", str(tmp_path / "f"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    keys = {"max_compression_ratio", "max_tension_ratio", "max_friction_utilisation", "min_normal_force_N"}
    assert keys | {"ok", "worst_frame", "worst_actuator"} <= set(summary)
    assert summary == json.loads((tmp_path / "f" / "forces.json").read_text())
    with np.load(tmp_path / "f" / "forces.npz") as d:
        assert d["axial_force"].shape == (6, 6) and d["contact_force"].shape == (6, 4, 3)
        assert d["friction_utilisation"].shape == (6,) and d["min_normal_force"].shape == (6,)
        np.testing.assert_array_equal(d["contact_force"][:, 3], 0.0)
        # frame by frame the same numbers as the library
        pos = robot.positions.copy()
        pos[3, 0] = 0.3
        s = solve_statics(robot, pos, [0, 1, 2])
        np.testing.assert_allclose(d["axial_force"][5], s.axial_force, rtol=1e-12, atol=1e-12)
        comp = -d["axial_force"].min()
    assert summary["ok"] and summary["max_compression_ratio"] == pytest.approx(comp / 100.0)
    assert (tmp_path / "f" / "forces.png").stat().st_size > 0


def test_broken_limit_names_frame_and_actuator(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    robot = _tripod().with_limits(max_compression=12.0)
    path = _apex_walk(tmp_path, robot)
    assert main(["forces", str(path), "--out", str(tmp_path / "f"), "--no-figure"]) == 1
    out = capsys.readouterr().out
    s = json.loads((tmp_path / "f" / "forces.json").read_text())
    with np.load(tmp_path / "f" / "forces.npz") as d:
        t = d["axial_force"]
    frame, act = np.argwhere(-t > 12.0)[0]
    assert f"frame {frame}: actuator {act} (" in s["violation"] and "compression" in s["violation"]
    assert s["violation"] in out and not s["ok"]
    assert s["worst_frame"] == int(np.argmax(-t.min(axis=1)))


def test_robot_supplies_missing_parameters(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bare = _tripod().with_limits(max_compression=None, max_tension=None)
    path = _apex_walk(tmp_path, bare, mu=0.05)
    assert main(["forces", str(path), "--out", str(tmp_path / "a"), "--json", "--no-figure"]) == 1  # mu 0.05 slides
    s = json.loads(capsys.readouterr().out)
    assert s["max_compression_ratio"] is None and s["mu"] == 0.05 and "friction needed" in s["violation"]
    rfile = save_robot(_tripod().with_limits(max_compression=12.0), tmp_path / "r.json")
    args = ["forces", str(path), "--robot", str(rfile), "--mu", "0.9", "--out", str(tmp_path / "b"), "--json"]
    assert main([*args, "--no-figure"]) == 1
    s = json.loads(capsys.readouterr().out)
    assert s["max_compression_ratio"] > 1 and s["mu"] == 0.9


@pytest.mark.parametrize(
    ("extra", "message"),
    [(["--mu", "0"], "--mu: must be a positive"), (["--robot", "octahedron"], "--robot: 'octahedron' has 6 vertices")],
)
def test_bad_input_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str], extra, message) -> None:
    path = _apex_walk(tmp_path, _tripod())
    assert main(["forces", str(path), "--out", str(tmp_path / "f"), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_viewer_colours_by_force(tmp_path: Path) -> None:
    from larkit.outputs.html import read_viewer_data
    from larkit.statics.history import force_history
    from larkit.trajectory import load_trajectory

    robot = _tripod()
    path = _apex_walk(tmp_path, robot)
    page = tmp_path / "v.html"
    assert main(["render", str(path), "--to", str(page), "--color", "force"]) == 0
    doc = read_viewer_data(page)
    assert doc["color"]["default"] == "force" and "force" in doc["color"]
    expect = force_history(load_trajectory(path)).axial_force
    np.testing.assert_allclose(doc["axial_force"], expect, rtol=1e-4, atol=1e-6)
    assert doc["color"]["force"]["max"] == pytest.approx(np.abs(expect).max(), rel=1e-6)
    assert 'state.color === "force"' in page.read_text()
    assert main(["render", str(path), "--to", str(tmp_path / "v.gif"), "--color", "force"]) == 2


def test_carry_per_frame(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--carry: the tripod on ice slides elastically on every frame, yet a base tension holds it."""
    from larkit.statics import carriable

    robot = _tripod()
    path = _apex_walk(tmp_path, robot, mu=0.01)
    assert main(["forces", str(path), "--out", str(tmp_path / "f"), "--carry", "--json", "--no-figure"]) == 1
    s = json.loads(capsys.readouterr().out)
    assert "friction needed" in s["violation"] and s["carriable_every_frame"] and s["frames_not_carriable"] == 0
    with np.load(tmp_path / "f" / "forces.npz") as d:
        pos = robot.positions.copy()
        pos[3, 0] = -0.3
        ref = carriable(robot, pos, [0, 1, 2], mu=0.01)
        assert d["carry_ratio"][0] == pytest.approx(ref.load_ratio, rel=1e-6) and d["carriable"].all()
