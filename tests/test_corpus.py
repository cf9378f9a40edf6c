"""The malformed-input corpus: one clear line, exit status 2, never a traceback."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from larkit.cli import main
from larkit.errors import InfeasibleStartError, NotRigidError
from larkit.preflight import require_controllable, require_feasible_start
from larkit.robot_io import load_robot

CORPUS = Path(__file__).parent / "corpus"
EXPECTED = json.loads((CORPUS / "expected.json").read_text())


def _larkit(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "larkit", *args], capture_output=True, text=True, timeout=120)


def test_every_corpus_file_is_listed() -> None:
    robots = {name for group in ("robots", "infeasible_starts", "not_controllable") for name in EXPECTED[group]}
    assert robots == {p.name for p in (CORPUS / "robots").iterdir()}
    for folder in ("targets", "waypoints", "trajectories"):
        assert set(EXPECTED[folder]) == {p.name for p in (CORPUS / folder).iterdir()}, folder


def _one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str], message: str, where: str) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert where in err[0] and message in err[0], err[0]


@pytest.mark.parametrize(("name", "message"), sorted(EXPECTED["robots"].items()))
def test_malformed_robot_file(name: str, message: str) -> None:
    path = CORPUS / "robots" / name
    proc = _larkit("info", str(path))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert str(path) in lines[0] and message in lines[0], lines[0]


@pytest.mark.parametrize(("name", "message"), sorted(EXPECTED["infeasible_starts"].items()))
def test_infeasible_start_is_refused_with_the_constraints_named(name: str, message: str) -> None:
    robot = load_robot(CORPUS / "robots" / name)
    with pytest.raises(InfeasibleStartError, match="the start violates") as err:
        require_feasible_start(robot)
    assert message in str(err.value)


def test_non_rigid_robot_is_refused_where_control_needs_it() -> None:
    robot = load_robot(CORPUS / "robots" / "not_rigid.json")
    with pytest.raises(NotRigidError, match=EXPECTED["not_controllable"]["not_rigid.json"]):
        require_controllable(robot)


@pytest.mark.parametrize(
    ("name", "message"), sorted({**EXPECTED["infeasible_starts"], **EXPECTED["not_controllable"]}.items())
)
@pytest.mark.parametrize("task", ["locomote", "morph"])
def test_tasks_refuse_a_bad_start_before_writing(tmp_path: Path, capsys, task: str, name: str, message: str) -> None:
    path = str(CORPUS / "robots" / name)
    extra = ["--target", "cube"] if task == "morph" else []
    out = tmp_path / "run"
    _one_line_error(capsys, [task, path, *extra, "--out", str(out), "--quiet"], message, "robot")
    assert not out.exists()


@pytest.mark.parametrize(("name", "message"), sorted(EXPECTED["targets"].items()))
def test_malformed_target(tmp_path: Path, capsys, name: str, message: str) -> None:
    path = str(CORPUS / "targets" / name)
    _one_line_error(capsys, ["morph", "pyramid34", "--target", path, "--out", str(tmp_path), "--quiet"], message, path)


@pytest.mark.parametrize(("name", "message"), sorted(EXPECTED["waypoints"].items()))
def test_malformed_waypoints(tmp_path: Path, capsys, name: str, message: str) -> None:
    path = str(CORPUS / "waypoints" / name)
    _one_line_error(capsys, ["locomote", "pyramid34", "--path", path, "--out", str(tmp_path), "--quiet"], message, path)


@pytest.mark.parametrize(("name", "message"), sorted(EXPECTED["trajectories"].items()))
@pytest.mark.parametrize("command", [["check"], ["render", "--to", "x.png"], ["export", "--to", "x.csv"]])
def test_malformed_trajectory(tmp_path: Path, capsys, command: list[str], name: str, message: str) -> None:
    path = str(CORPUS / "trajectories" / name)
    argv = [command[0], path, *[str(tmp_path / a) if a.startswith("x.") else a for a in command[1:]]]
    _one_line_error(capsys, argv, message, path)


OPTIONS_OUT_OF_RANGE = [
    (["locomote", "pyramid34", "--dt", "-0.1"], "--dt"),
    (["locomote", "pyramid34", "--speed", "0"], "--speed"),
    (["locomote", "pyramid34", "--max-steps", "-5"], "--max-steps"),
    (["locomote", "pyramid34", "--cost", "fastest"], "--cost"),
    (["locomote", "pyramid34", "--terrain", "slope:95"], "slope"),
    (["locomote", "pyramid34", "--fail-actuator", "500@1"], "500"),
    (["morph", "pyramid34", "--target", "cube", "--iterations", "-1"], "--iterations"),
    (["morph", "pyramid34", "--target", "cube", "--kappa", "-1"], "--kappa"),
    (["morph", "pyramid34", "--target", "sphere"], "sphere"),
    (["demo", "--jobs", "0"], "--jobs"),
]


@pytest.mark.parametrize(
    ("argv", "where"), OPTIONS_OUT_OF_RANGE, ids=[" ".join(a[2:]) or a[0] for a, _ in OPTIONS_OUT_OF_RANGE]
)
def test_options_out_of_range(tmp_path: Path, capsys, argv: list[str], where: str) -> None:
    try:
        rc = main([*argv, "--out", str(tmp_path / "o")] + (["--quiet"] if argv[0] != "demo" else []))
    except SystemExit as exc:  # argparse's own choices check
        rc = int(exc.code or 0)
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and where in err[0], err


def test_min_sigma_above_the_start_is_refused(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    _one_line_error(
        capsys, ["locomote", "tetrahedron", "--min-sigma", "10", "--out", str(out), "--quiet"], "already", "--min-sigma"
    )


def test_resume_with_the_other_task_names_the_right_command(tmp_path: Path, capsys) -> None:
    loco, morph = tmp_path / "loco", tmp_path / "morph"
    assert main(["locomote", "tetrahedron", "--max-steps", "2", "--out", str(loco), "--quiet"]) in (0, 1)
    assert main(["morph", "tetrahedron", "--target", "cube", "--iterations", "1", "--out", str(morph), "--quiet"]) == 0
    capsys.readouterr()
    _one_line_error(capsys, ["locomote", "--resume", str(morph)], "larkit morph --resume", str(morph))
    _one_line_error(capsys, ["morph", "--resume", str(loco)], "larkit locomote --resume", str(loco))


RUN_CASES = sorted(EXPECTED["runs"].items())


def test_every_damaged_run_folder_is_listed() -> None:
    assert set(EXPECTED["runs"]) == {p.name for p in (CORPUS / "runs").iterdir()}


@pytest.mark.parametrize(("name", "expected"), RUN_CASES, ids=[n for n, _ in RUN_CASES])
def test_resume_of_a_damaged_run_folder(tmp_path: Path, capsys, name: str, expected: list[str]) -> None:
    command, message = expected
    source = CORPUS / "runs" / name
    target = tmp_path / name
    if source.is_dir():
        shutil.copytree(source, target)  # a resume may write: never into the corpus
    else:
        shutil.copy(source, target)
    before = {p.name: p.read_bytes() for p in target.iterdir()} if target.is_dir() else None
    _one_line_error(capsys, [command, "--resume", str(target), "--quiet"], message, name)
    if before is not None:  # refused before anything was written
        assert {p.name: p.read_bytes() for p in target.iterdir()} == before


@pytest.mark.parametrize("command", ["locomote", "morph"])
def test_resume_of_an_empty_or_missing_folder(tmp_path: Path, capsys, command: str) -> None:
    _one_line_error(capsys, [command, "--resume", str(tmp_path), "--quiet"], "not a run folder (no run.json)", "run")
    gone = tmp_path / "gone"
    _one_line_error(capsys, [command, "--resume", str(gone), "--quiet"], "no such folder", str(gone))


def test_a_damaged_run_folder_gives_no_traceback_from_the_console_script(tmp_path: Path) -> None:
    shutil.copytree(CORPUS / "runs" / "loco-run-waypoints-abc", tmp_path / "r")
    proc = _larkit("locomote", "--resume", str(tmp_path / "r"), "--quiet")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
