"""The run driver: one task's frames into a run folder (or into memory), crash-safe and resumable.

Shared by locomotion and morphing (and, through the CLI, by the demo's sub-runs). A task
(:class:`Task`: :class:`larkit.locomotion.rundir.LocomotionTask`,
:class:`larkit.morphing.rundir.MorphTask`) gives its run description, its start frame, a
generator of frames, its summary and its figures; this module does the rest, the same way
for every task:

* layout: ``DIR/run.json`` (everything the run depends on, written before the first
  step), ``DIR/trajectory.npz`` (:class:`~larkit.trajectory.TrajectoryWriter`) and
  ``DIR/summary.json`` (``"complete": false`` until the run ends), and the figures;
  every file a previous run of either task left in ``DIR`` is removed first;
* flushing: the trajectory and the summary are rewritten together at least every
  ``flush_every_s``;
* SIGTERM becomes the clean stop of Ctrl-C (SIGINT): everything appended is saved and
  the summary says ``"stop_reason": "interrupted"``;
* closing: the final trajectory, the independent check (:func:`worst_constraint`), the
  figures; an interrupt while closing is marked, and ``--resume`` redoes the closing;
* resume: one format-version check, one validation of every file (a damaged folder is an
  :class:`~larkit.errors.InputError` naming the file), the same early return on a
  finished run, then the frames from the last saved one.

Without a folder (``out=None``) the frames go to memory: nothing is written, drawn or
printed, and the trajectory is the one the folder's ``trajectory.npz`` would hold, bit
for bit (the same writer makes it).
"""

from __future__ import annotations

import importlib
import json
import math
import sys
import time
from collections.abc import Generator
from pathlib import Path
from typing import Any, Protocol

from .errors import InputError
from .frames import Frame, Stop
from .runio import sigterm_as_interrupt, write_json_atomic

__all__ = ["RUN_VERSION", "TASKS", "Task", "execute", "resume", "worst_constraint"]

#: ``version`` of ``run.json`` (every task).
RUN_VERSION = 1
#: The task classes by trajectory ``task`` (imported when a folder is resumed).
TASKS = {"locomotion": "larkit.locomotion.rundir:LocomotionTask", "morph": "larkit.morphing.rundir:MorphTask"}
#: CLI command of each task (for the hint on a folder of the other task).
COMMANDS = {"locomotion": "locomote", "morph": "morph"}
#: The writer's own timer is off: the driver flushes the trajectory and the summary together.
_NEVER = 1e18
_TRAJECTORY, _SUMMARY, _RUN = "trajectory.npz", "summary.json", "run.json"


class Task(Protocol):
    """What a task gives the driver (see :class:`larkit.locomotion.rundir.LocomotionTask`)."""

    kind: str  #: the trajectory's ``task``: "locomotion" | "morph"
    files: dict[str, str]  #: name -> file of the folder
    run: dict[str, Any]  #: the content of run.json
    robot: Any
    wall_before: float  #: wall time spent before the driver starts (s)
    state_keys: tuple[str, ...]  #: per-frame records a trajectory needs to be resumed
    summary_steps_key: str  #: the summary's count of frames after the first

    def static(self) -> dict[str, Any]: ...
    def first_frame(self) -> Frame: ...
    def steps(self, traj: Any) -> Generator[Frame, None, Stop]: ...
    def where(self, traj: Any) -> dict[str, Any]: ...
    def summary(
        self, traj: Any, stop: Stop | None, *, complete: bool, step_times: list[float], wall_time_s: float
    ) -> dict[str, Any]: ...
    def figures(self, traj: Any, out: Path) -> None: ...
    def progress(self, traj: Any) -> dict[str, Any]: ...
    def postfix(self, frame: Frame) -> dict[str, Any] | None: ...


def worst_constraint(traj: Any) -> dict[str, Any]:
    """The independent checker's verdict for a summary: largest violation (0: none), ok, which, time (s)."""
    from .check import check_trajectory

    t0 = time.perf_counter()
    report = check_trajectory(traj)
    worst = min(report.results, key=lambda r: r.worst)
    return {
        "max_constraint_violation": max(0.0, -float(worst.worst)),
        "check_ok": bool(report.ok),
        "worst_constraint": f"{worst.name}: {worst.where}",
        "check_time_s": time.perf_counter() - t0,
    }


def _memory_writer(task: Task) -> Any:
    from .trajectory import TrajectoryWriter

    class MemoryWriter(TrajectoryWriter):
        """The trajectory writer without a file: the same arrays, never written."""

        def flush(self) -> None:
            pass

        def close(self) -> Any:
            if self._result is None:
                self._result = self.trajectory(complete=True)
                self._closed = True
            return self._result

    return MemoryWriter("<memory>", task.robot, task=task.kind, static=task.static(), flush_every_s=_NEVER)


def _record(writer: Any, frame: Frame) -> None:
    writer.append(
        frame.time,
        frame.positions,
        length_rates=frame.length_rates,
        contacts=frame.contacts,
        rolled=frame.rolled,
        **frame.records,
    )


def _folder(out: str | Path) -> Path:
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot make the folder ({exc.strerror or exc})") from None
    return out


def _clean(out: Path) -> None:
    """Remove every file a previous run of any task left: none may pass for this run's."""
    names = {_TRAJECTORY, _SUMMARY, _RUN}
    for spec in TASKS.values():
        names |= set(_task_class(spec).files.values())
    for name in sorted(names):
        (out / name).unlink(missing_ok=True)


def _task_class(spec: str) -> Any:
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


def execute(
    task: Task,
    out: str | Path | None,
    *,
    progress: bool = False,
    figures: bool = True,
    check: bool = True,
    flush_every_s: float = 1.0,
) -> tuple[Any, dict[str, Any]]:
    """Run ``task`` from its start frame into the folder ``out`` (None: in memory).

    Returns
    -------
    trajectory : Trajectory
    summary : dict
        The keys of ``summary.json``.

    Raises
    ------
    InputError
        ``out`` is a file or cannot be made, or a bad ``flush_every_s``.
        ``KeyboardInterrupt`` (SIGINT, or SIGTERM with a folder) after the files are saved.
    """
    if not (isinstance(flush_every_s, (int, float)) and math.isfinite(flush_every_s) and flush_every_s >= 0):
        raise InputError(f"flush_every_s: must be >= 0, got {flush_every_s!r}")
    if out is None:
        writer = _memory_writer(task)
        _record(writer, task.first_frame())
        return _drive(task, writer, None, progress=progress, figures=False, check=check, wall_before=task.wall_before,
                      flush_every_s=math.inf)  # fmt: skip
    from .trajectory import TrajectoryWriter

    folder = _folder(out)
    with sigterm_as_interrupt():
        _clean(folder)
        write_json_atomic(folder / _RUN, task.run)
        writer = TrajectoryWriter(
            folder / _TRAJECTORY, task.robot, task=task.kind, static=task.static(), flush_every_s=_NEVER
        )
        _record(writer, task.first_frame())
        writer.flush()
        return _drive(
            task,
            writer,
            folder,
            progress=progress,
            figures=figures,
            check=check,
            wall_before=task.wall_before,
            flush_every_s=flush_every_s,
        )


def _drive(
    task: Task,
    writer: Any,
    out: Path | None,
    *,
    progress: bool,
    figures: bool,
    check: bool,
    wall_before: float,
    flush_every_s: float,
) -> tuple[Any, dict[str, Any]]:
    """Append the task's frames from the writer's last one until it stops; keep the summary current."""
    from tqdm import tqdm

    t_wall = time.perf_counter()
    step_times: list[float] = []
    stop: Stop | None = None

    def write_summary(complete: bool) -> dict[str, Any]:
        # Wall time of the run itself: the checker and the figures are timed apart.
        wall = wall_before + time.perf_counter() - t_wall
        traj = writer.trajectory(complete=complete)
        s = task.summary(traj, stop, complete=complete, step_times=step_times, wall_time_s=wall)
        if check and complete:
            s.update(worst_constraint(traj))
        if out is not None:
            write_json_atomic(out / _SUMMARY, s)
        return s

    traj = writer.trajectory()
    bar = tqdm(
        **task.progress(traj),
        file=sys.stderr,
        disable=not (progress and sys.stderr.isatty()),
        dynamic_ncols=True,
    )
    frames = task.steps(traj)
    write_summary(False)
    last_flush = time.perf_counter()
    try:
        with bar:
            while True:
                try:
                    frame = next(frames)
                except StopIteration as end:
                    stop = end.value
                    break
                _record(writer, frame)
                step_times.append(frame.step_time_s)
                bar.update(1)
                if not bar.disable and len(step_times) % 10 == 0 and (post := task.postfix(frame)):
                    bar.set_postfix(**post)
                if time.perf_counter() - last_flush >= flush_every_s:
                    writer.flush()
                    write_summary(False)
                    last_flush = time.perf_counter()
    except KeyboardInterrupt:
        stop = Stop("interrupted", task.where(writer.trajectory()))
        writer.flush()
        write_summary(False)
        raise
    except BaseException as exc:
        stop = Stop("error", {**task.where(writer.trajectory()), "why": f"{type(exc).__name__}: {exc}"})
        writer.flush()
        write_summary(False)
        raise
    try:
        final = writer.close()
        summary = write_summary(True)
        if figures and out is not None:
            t_fig = time.perf_counter()
            task.figures(final, out)
            summary["figures_time_s"] = time.perf_counter() - t_fig
            write_json_atomic(out / _SUMMARY, summary)
    except KeyboardInterrupt:
        # Interrupted while closing (check, figures): every frame is saved, but the run did
        # not finish; --resume redoes the closing.
        stop = Stop("interrupted", {**task.where(writer.trajectory()), "while": "closing"})
        write_summary(False)
        raise
    return final, summary


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _no_constant(name: str) -> Any:
    # larkit writes strict JSON (write_json_atomic): a NaN or Infinity means a damaged file,
    # and would fail the summary written from it later.
    raise ValueError(f"{name} is not a number larkit writes")


def _read_json(path: Path, what: str) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InputError(f"{path}: not a readable {what} ({type(exc).__name__}: {_one_line(exc)})") from None


def _kind_of(run: dict[str, Any]) -> str | None:
    if "path" in run and "target" not in run:
        return "locomotion"
    if "target" in run and "path" not in run:
        return "morph"
    return None


def open_run(out: str | Path, kind: str | None = None) -> tuple[Task, Any, dict[str, Any]]:
    """Read and validate a run folder: its task, its trajectory and its last summary (or ``{}``).

    Raises
    ------
    InputError
        One line naming the folder or file: not a folder, no run in it, a run of another
        task than ``kind``, another version, a malformed ``run.json`` or ``summary.json``,
        a trajectory missing, unreadable, of another robot or task, or shorter than the
        summary says.
    """
    from .trajectory import load_trajectory

    out = Path(out)
    if not out.is_dir():
        raise InputError(f"--resume {out}: {'a file' if out.exists() else 'no such folder'}, not a run folder")
    run_file, traj_file, summary_file = out / _RUN, out / _TRAJECTORY, out / _SUMMARY
    if not run_file.is_file():
        raise InputError(f"--resume {out}: not a run folder (no {_RUN})")
    run = _read_json(run_file, "run description")
    if not isinstance(run, dict):
        raise InputError(f"{run_file}: cannot resume from it (a JSON {type(run).__name__}, not an object)")
    found = _kind_of(run)
    if found is None:
        raise InputError(f"{run_file}: cannot resume from it (neither a locomotion run nor a morph run)")
    if kind is not None and found != kind:
        raise InputError(
            f"--resume {out}: a {found} run, not a {kind} run: "
            f"continue it with `larkit {COMMANDS[found]} --resume {out}`"
        )
    if run.get("version") != RUN_VERSION:
        raise InputError(f"{run_file}: cannot resume from it (unsupported version {run.get('version')!r})")
    if not traj_file.is_file():
        raise InputError(f"--resume {out}: no {_TRAJECTORY} (nothing to resume from)")
    traj = load_trajectory(traj_file)
    if traj.task != found:
        raise InputError(f"{traj_file}: a {traj.task!r} trajectory, not a {found} one")
    cls = _task_class(TASKS[found])
    try:
        task = cls.from_run(run, traj)
    except InputError as exc:
        raise InputError(f"{run_file}: cannot resume from it ({_one_line(exc)})") from None
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError) as exc:
        raise InputError(f"{run_file}: cannot resume from it ({type(exc).__name__}: {_one_line(exc)})") from None
    _same_run(task, traj, traj_file)
    previous: dict[str, Any] = {}
    if summary_file.is_file():
        previous = _read_json(summary_file, "summary")
        if not isinstance(previous, dict):
            raise InputError(f"{summary_file}: not a summary (a JSON {type(previous).__name__}, not an object)")
        steps = previous.get(cls.summary_steps_key, 0)
        if not isinstance(steps, int) or isinstance(steps, bool) or steps < 0:
            raise InputError(f"{summary_file}: {cls.summary_steps_key!r} must be a whole number >= 0, got {steps!r}")
        if steps > traj.n_frames - 1:
            raise InputError(
                f"{traj_file}: {traj.n_frames} frames, shorter than {summary_file.name} says "
                f"({steps} {cls.summary_steps_key}): the folder is damaged"
            )
        if previous.get("complete") is True and not traj.complete:
            raise InputError(f"{traj_file}: marked incomplete, but {summary_file.name} says the run is complete")
    return task, traj, previous


def _same_run(task: Task, traj: Any, traj_file: Path) -> None:
    import numpy as np

    robot = task.robot
    if traj.task != task.kind:
        raise InputError(f"{traj_file}: a {traj.task!r} trajectory, not a {task.kind} one")
    same = (
        traj.robot_name == robot.name
        and traj.n_vertices == robot.n_vertices
        and np.array_equal(traj.edges, robot.edges)
        and float(traj.min_length) == robot.limits.min_length
        and float(traj.max_length) == robot.limits.max_length
        and float(traj.diameter) == robot.limits.diameter
    )
    if not same:
        raise InputError(
            f"{traj_file}: of another robot than {_RUN} describes ({traj.robot_name!r}, {traj.n_vertices} vertices)"
        )
    missing = [k for k in task.state_keys if k not in traj.extra or traj.extra[k].shape[:1] != (traj.n_frames,)]
    if missing:
        raise InputError(f"{traj_file}: no per-frame {missing[0]!r} in it: not written by larkit {COMMANDS[task.kind]}")


def resume(
    out: str | Path,
    *,
    kind: str | None = None,
    progress: bool = False,
    figures: bool = True,
    check: bool = True,
    flush_every_s: float = 1.0,
) -> tuple[Any, dict[str, Any]]:
    """Continue the run saved in ``out`` from its last saved frame; a finished run is returned as is.

    ``kind`` (``"locomotion"`` or ``"morph"``) refuses a folder of the other task.

    Returns
    -------
    trajectory, summary
        As :func:`execute`.

    Raises
    ------
    InputError
        See :func:`open_run`.
    """
    from .trajectory import TrajectoryWriter

    task, traj, previous = open_run(out, kind)
    if previous.get("complete") is True:
        return traj, previous
    folder = Path(out)
    with sigterm_as_interrupt():
        # The task's static keys stay static even when their length equals the frame count.
        static = tuple(task.static())
        writer = TrajectoryWriter.resume(folder / _TRAJECTORY, task.robot, flush_every_s=_NEVER, static_keys=static)
        wall = previous.get("wall_time_s")
        return _drive(
            task,
            writer,
            folder,
            progress=progress,
            figures=figures,
            check=check,
            wall_before=float(wall) if isinstance(wall, (int, float)) and math.isfinite(wall) else 0.0,
            flush_every_s=flush_every_s,
        )
