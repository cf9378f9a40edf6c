"""Make the damaged run folders of ``tests/corpus/runs/`` (issue 14 item 2).

Usage: ``python tests/corpus/make_runs.py`` from the repository root. Two short, honest
runs are made with the API (a locomotion run of ``octahedron``... see BASE), and each
damage is applied to a copy: the corpus holds the damaged copies only. Every folder is
listed in ``expected.json`` under ``"runs"`` with the command that resumes it and a
fragment of the one-line message.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import larkit

HERE = Path(__file__).parent
RUNS = HERE / "runs"


def _json(path: Path) -> object:
    return json.loads(path.read_text())


def _put(path: Path, data: object) -> None:
    path.write_text(json.dumps(data, indent=1))


def _edit_run(edit: Callable[[dict], object]) -> Callable[[Path], None]:
    def apply(d: Path) -> None:
        run = _json(d / "run.json")
        assert isinstance(run, dict)
        result = edit(run)
        _put(d / "run.json", run if result is None else result)

    return apply


def _edit_summary(edit: Callable[[dict], None]) -> Callable[[Path], None]:
    def apply(d: Path) -> None:
        s = _json(d / "summary.json")
        assert isinstance(s, dict)
        edit(s)
        _put(d / "summary.json", s)

    return apply


def _text(name: str, text: str) -> Callable[[Path], None]:
    return lambda d: (d / name).write_text(text)


def _truncate(d: Path) -> None:
    data = (d / "trajectory.npz").read_bytes()
    (d / "trajectory.npz").write_bytes(data[: len(data) // 2])


def _set(keys: tuple[str, ...], value: object) -> Callable[[dict], None]:
    def edit(run: dict) -> None:
        for k in keys[:-1]:
            run = run[k]
        run[keys[-1]] = value

    return edit


def _drop(key: str) -> Callable[[dict], None]:
    return lambda run: run.pop(key) and None


#: name -> (base run, damage, command resuming it, message fragment)
DAMAGES: dict[str, tuple[str, Callable[[Path], None], str, str]] = {
    "loco-run-array": ("loco", _edit_run(lambda r: [1, 2, 3]), "locomote", "a JSON list, not an object"),
    "loco-run-not-json": ("loco", _text("run.json", '{"version": 1, "path": '), "locomote", "not a readable"),
    "loco-run-no-robot": ("loco", _edit_run(_drop("robot")), "locomote", "KeyError: 'robot'"),
    "loco-run-no-options": ("loco", _edit_run(_drop("options")), "locomote", "KeyError: 'options'"),
    "loco-run-waypoints-abc": ("loco", _edit_run(_set(("path", "waypoints"), "abc")), "locomote", "ValueError"),
    "loco-run-waypoints-3d": (
        "loco", _edit_run(_set(("path", "waypoints"), [[0.1, 0.2, 0.3]])), "locomote", "'waypoints': expected shape",
    ),
    "loco-run-start-nan": ("loco", _edit_run(_set(("path", "start"), [None, 0.0])), "locomote", "'start'"),
    "loco-run-dt-string": ("loco", _edit_run(_set(("options", "dt"), "fast")), "locomote", "--dt"),
    "loco-run-cost-number": ("loco", _edit_run(_set(("options", "cost"), 3)), "locomote", "--cost"),
    "loco-run-unknown-option": ("loco", _edit_run(_set(("options", "colour"), "red")), "locomote", "colour"),
    "loco-run-option-missing": ("loco", _edit_run(lambda r: _drop("cost")(r["options"])), "locomote", "lacks 'cost'"),
    "loco-run-recovery-number": ("loco", _edit_run(_set(("options", "recovery"), 2)), "locomote", "'recovery' must be"),
    "loco-run-nan": ("loco", _text("run.json", '{"version": NaN, "path": {}}'), "locomote", "NaN is not a number"),
    "morph-run-nan-option": (
        "morph", _edit_run(_set(("options",), {"": float("nan")})), "morph", "NaN is not",
    ),
    "loco-run-fault-string": (
        "loco",
        _edit_run(_set(("options", "fail_actuator"), "x")),
        "locomote",
        "--fail-actuator: must be an actuator index, got 'x'",
    ),
    "loco-run-terrain-bad": ("loco", _edit_run(_set(("terrain",), {"kind": "moon"})), "locomote", "run.json"),
    "loco-run-version": ("loco", _edit_run(_set(("version",), 2)), "locomote", "unsupported version 2"),
    "loco-run-neither-task": ("loco", _edit_run(lambda r: {"version": 1}), "locomote", "neither a locomotion run"),
    "loco-run-robot-bad": ("loco", _edit_run(_set(("robot", "edges"), [[0, 99]])), "locomote", "run.json"),
    "loco-summary-garbage": ("loco", _text("summary.json", "\x00\x01 not json"), "locomote", "not a readable summary"),
    "loco-summary-array": ("loco", _text("summary.json", "[]"), "locomote", "not a summary"),
    "loco-summary-steps-string": ("loco", _edit_summary(_set(("steps",), "many")), "locomote", "'steps' must be"),
    "loco-trajectory-shorter": ("loco", _edit_summary(_set(("steps",), 500)), "locomote", "shorter than"),
    "loco-trajectory-truncated": ("loco", _truncate, "locomote", "trajectory.npz"),
    "loco-trajectory-missing": ("loco", lambda d: (d / "trajectory.npz").unlink(), "locomote", "no trajectory.npz"),
    "loco-trajectory-text": ("loco", _text("trajectory.npz", "positions,edges\n"), "locomote", "not a readable .npz"),
    "loco-trajectory-other-robot": (
        "loco",
        lambda d: shutil.copy(d.parent / "_other" / "trajectory.npz", d / "trajectory.npz"),
        "locomote",
        "of another robot",
    ),
    "loco-trajectory-of-morph": (
        "loco",
        lambda d: shutil.copy(d.parent / "_morph" / "trajectory.npz", d / "trajectory.npz"),
        "locomote",
        "not a locomotion one",
    ),
    "loco-complete-summary-incomplete-trajectory": (
        "loco",
        lambda d: larkit.save_trajectory(
            _incomplete(larkit.load_trajectory(d / "trajectory.npz")), d / "trajectory.npz"
        ),
        "locomote",
        "marked incomplete",
    ),
    "loco-resumed-as-morph": ("loco", lambda d: None, "morph", "continue it with `larkit locomote --resume"),
    "morph-resumed-as-locomote": ("morph", lambda d: None, "locomote", "continue it with `larkit morph --resume"),
    "morph-run-target-string": ("morph", _edit_run(_set(("target",), "cube")), "morph", "'target' must be"),
    "morph-run-iterations-negative": ("morph", _edit_run(_set(("options", "iterations"), -4)), "morph", "--iterations"),
    "morph-run-options-list": ("morph", _edit_run(_set(("options",), [1, 2])), "morph", "'options' must be"),
    "morph-run-version": ("morph", _edit_run(_drop("version")), "morph", "unsupported version None"),
    "morph-summary-iterations-more": ("morph", _edit_summary(_set(("iterations",), 10**6)), "morph", "shorter than"),
    "morph-trajectory-truncated": ("morph", _truncate, "morph", "trajectory.npz"),
    "morph-trajectory-missing": ("morph", lambda d: (d / "trajectory.npz").unlink(), "morph", "no trajectory.npz"),
    "morph-trajectory-of-locomotion": (
        "morph",
        lambda d: shutil.copy(d.parent / "_loco" / "trajectory.npz", d / "trajectory.npz"),
        "morph",
        "not a morph one",
    ),
}  # fmt: skip


def _incomplete(traj: object) -> object:
    traj.complete = False  # type: ignore[attr-defined]
    return traj


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        larkit.locomote("octet-1x1x1", max_steps=2, out=base / "_loco", figures=False, check=False)
        larkit.locomote("pyramid34", max_steps=1, out=base / "_other", figures=False, check=False)
        larkit.morph("octahedron", target="cube", iterations=2, points=60, out=base / "_morph", figures=False)
        shutil.rmtree(RUNS, ignore_errors=True)
        RUNS.mkdir()
        expected = {}
        for name, (which, damage, command, message) in DAMAGES.items():
            work = base / name
            shutil.copytree(base / f"_{which}", work)
            damage(work)
            shutil.copytree(work, RUNS / name)
            expected[name] = [command, message]
        (RUNS / "not-a-folder.txt").write_text("a file given where a run folder is expected\n")
        expected["not-a-folder.txt"] = ["locomote", "a file, not a run folder"]
    data = json.loads((HERE / "expected.json").read_text())
    data["runs"] = expected
    (HERE / "expected.json").write_text(json.dumps(data, indent=2) + "\n")


if __name__ == "__main__":
    main()
