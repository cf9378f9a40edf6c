"""A locomotion run in a directory: written as it goes, crash-safe, resumable.

``DIR/run.json`` holds everything the run depends on (the robot itself, the waypoints,
the options, the terrain), written before the first step; ``DIR/trajectory.npz`` is
rewritten atomically at least every second by :class:`larkit.trajectory.TrajectoryWriter`;
``DIR/summary.json`` is rewritten with it, marked ``"complete": false`` until the run ends.
SIGTERM is turned into the same clean stop as Ctrl-C (SIGINT): the trajectory is flushed
and the summary says ``"stop_reason": "interrupted"``. :func:`resume_locomotion` reopens
such a directory and continues from its last saved frame; because the loop's state is
stored with every frame, the result is the trajectory of an uninterrupted run, bit for bit.
Figures (Fig. 3 snapshots, Fig. 4 centre-of-mass path, Fig. 5 constraint history) are
drawn when the run ends.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..model import Robot
from ..runio import sigterm_as_interrupt, write_json_atomic
from .contacts import contact_vertices
from .controller import Controller, LocomotionOptions, Stop, clearance_at, contact_mask, place_robot
from .paths import WaypointPath, distance_to_polyline
from .recovery import RecoveryState

__all__ = ["FILES", "resume_locomotion", "run_locomotion", "summarize"]

#: Files of a run directory.
FILES = {
    "trajectory": "trajectory.npz",
    "summary": "summary.json",
    "run": "run.json",
    "com_path": "fig4_com_path.png",
    "constraints": "fig5_constraints.png",
    "snapshots": "fig3_snapshots.png",
}
_RUN_VERSION = 1
#: The writer's own timer is disabled: the loop flushes the trajectory and the summary together.
_NEVER = 1e18
_STATE_KEYS = ("ctl_waypoint", "ctl_level", "ctl_left", "ctl_events", "roll_count", "step_level")


def _max_violation(traj: Any) -> tuple[float, bool, str]:
    """Largest violation over every constraint class by the independent checker (0: none)."""
    from ..check import check_trajectory

    report = check_trajectory(traj)
    worst = max(report.results, key=lambda r: -r.worst)
    return max(0.0, -float(worst.worst)), bool(report.ok), f"{worst.name}: {worst.where}"


def summarize(
    traj: Any,
    run: dict[str, Any],
    stop: Stop | None,
    *,
    complete: bool,
    step_times: list[float],
    wall_time_s: float,
    check: bool,
) -> dict[str, Any]:
    """The ``summary.json`` of a run (see docs/locomotion.md for every key)."""
    x = traj.extra
    T = traj.n_frames
    waypoints = np.asarray(run["path"]["waypoints"], dtype=np.float64)
    polyline = np.vstack([np.asarray(run["path"]["start"])[None, :], waypoints])
    err = distance_to_polyline(traj.com[:, :2], polyline)
    reached = int(stop.details.get("waypoints_reached", x["ctl_waypoint"][-1])) if stop else int(x["ctl_waypoint"][-1])
    summary: dict[str, Any] = {
        "complete": complete,
        "completed": bool(stop is not None and stop.reason == "completed"),
        "stop_reason": stop.reason if stop else "running",
        "stop": stop.details if stop else {},
        "robot": traj.robot_name,
        "cost": run["options"]["cost"],
        "recovery": run["options"]["recovery"],
        "dt": run["options"]["dt"],
        "speed": run["options"]["speed"],
        "path": run["path"]["name"],
        "terrain": run["terrain"],
        "fault": (
            {"actuator": run["options"]["fail_actuator"], "time": run["options"]["fail_time"]}
            if run["options"]["fail_actuator"] is not None
            else None
        ),
        "waypoints_reached": reached,
        "waypoints_total": len(waypoints),
        "steps": T - 1,
        "rolls": int(np.sum(x["roll_count"])),
        "roll_steps": int(np.count_nonzero(traj.rolled)),
        "recoveries": int(x["ctl_events"][-1]),
        "recovery_steps": int(np.count_nonzero(x["step_level"] > 0)),
        "time_s": float(traj.time[-1]),
        "com_path_rms_error_m": float(np.sqrt(np.mean(err**2))),
        "com_path_max_error_m": float(np.max(err)),
        "final_com": traj.com[-1].tolist(),
        "min_clearance_bound_m": float(np.min(x["clearance_bound"])) if "clearance_bound" in x else None,
        "min_sigma": run["options"].get("min_sigma"),
        "sigma_min_lowest": float(np.min(x["sigma_min"])) if "sigma_min" in x else None,
        "max_constraint_violation": None,
        "check_ok": None,
        "step_time_median_ms": float(np.median(step_times) * 1e3) if step_times else None,
        "wall_time_s": wall_time_s,
        "files": dict(FILES),
    }
    if check:
        t0 = time.perf_counter()
        viol, ok, where = _max_violation(traj)
        summary.update(
            max_constraint_violation=viol, check_ok=ok, worst_constraint=where, check_time_s=time.perf_counter() - t0
        )
    return summary


def _figures(traj: Any, run: dict[str, Any], out: Path) -> None:
    from ..outputs.figures import plot_com_paths, plot_constraint_history, plot_snapshots

    polyline = np.vstack([np.asarray(run["path"]["start"])[None, :], np.asarray(run["path"]["waypoints"])])
    label = run["options"]["cost"] + ("" if run["options"]["recovery"] else " (no recovery)")
    plot_com_paths({label: traj}, polyline, out / FILES["com_path"])
    plot_constraint_history(traj, out / FILES["constraints"])
    plot_snapshots(traj, out / FILES["snapshots"], n=6)


def _frame_state(waypoint: int, rstate: RecoveryState, rolls: int, level: int, clearance: float) -> dict[str, Any]:
    """The controller state stored with a frame (what the loop needs to go on from it), and
    a lower bound of the smallest clearance over the step into it (left out for a robot
    without two actuators sharing no joint).

    The bound is the step's certified one, tight when actuators come close but loose when
    they are far apart; it is stored as ``clearance_bound``, not ``min_clearance``, so
    that Fig. 5 (``plot_constraint_history``) draws the exact clearance of every frame.
    """
    out: dict[str, Any] = {
        "ctl_waypoint": np.int64(waypoint),
        "ctl_level": np.int64(rstate.level),
        "ctl_left": np.int64(rstate.left),
        "ctl_events": np.int64(rstate.events),
        "roll_count": np.int64(rolls),
        "step_level": np.int64(level),
    }
    if math.isfinite(clearance):
        out["clearance_bound"] = np.float64(clearance)
    return out


def _loop(
    ctl: Controller,
    writer: Any,
    out: Path,
    run: dict[str, Any],
    *,
    progress: bool,
    figures: bool,
    check: bool,
    wall_before: float,
    flush_every_s: float,
) -> dict[str, Any]:
    """Step from the writer's last frame until the run stops; keep the summary current."""
    from tqdm import tqdm

    t_wall = time.perf_counter()
    traj = writer.trajectory()
    x = traj.extra
    ctl.restore_fault(traj.time, traj.lengths)
    pos = traj.positions[-1].copy()
    t = float(traj.time[-1])
    k = traj.n_frames - 1
    wp = int(x["ctl_waypoint"][-1])
    rstate = RecoveryState(int(x["ctl_level"][-1]), int(x["ctl_left"][-1]), int(x["ctl_events"][-1]))
    W = len(ctl.path.waypoints)
    step_times: list[float] = []
    rolls = int(np.sum(x["roll_count"]))
    stop: Stop | None = None
    last_summary = -math.inf

    def write_summary(complete: bool) -> dict[str, Any]:
        # Wall time of the run itself: the checker and the figures are timed apart.
        wall = wall_before + time.perf_counter() - t_wall
        tr = writer.trajectory(complete=complete)
        s = summarize(
            tr, run, stop, complete=complete, step_times=step_times, wall_time_s=wall, check=check and complete
        )
        write_json_atomic(out / FILES["summary"], s)
        return s

    bar = tqdm(
        total=ctl.options.max_steps,
        initial=k,
        desc=f"locomote {ctl.options.cost}",
        unit="step",
        file=sys.stderr,
        disable=not (progress and sys.stderr.isatty()),
        dynamic_ncols=True,
    )
    try:
        with bar:
            while True:
                wp = ctl.next_waypoint(pos, wp)
                if wp == W:
                    stop = Stop("completed", {"time": t, "waypoints_reached": W})
                    break
                if k >= ctl.options.max_steps:
                    stop = Stop("max_steps", {"time": t, "waypoints_reached": wp, "max_steps": ctl.options.max_steps})
                    break
                rec, rstate, stop = ctl.step(pos, t, wp, rstate)
                if rec is None:
                    assert stop is not None
                    stop.details["waypoints_reached"] = wp
                    stop.details["step"] = k
                    break
                k += 1
                pos, t = rec.positions, rec.time
                writer.append(
                    t,
                    pos,
                    length_rates=rec.L_dot,
                    contacts=contact_mask(len(pos), rec.contacts),
                    rolled=rec.n_rolls > 0,
                    **_frame_state(
                        waypoint=wp, rstate=rstate, rolls=rec.n_rolls, level=rec.level, clearance=rec.min_clearance
                    ),
                    **_sigma_record(ctl, rec.sigma_min, pos),
                )
                step_times.append(rec.step_time_s)
                rolls += rec.n_rolls
                bar.update(1)
                if k % 25 == 0 and not bar.disable:
                    bar.set_postfix(waypoint=f"{wp}/{W}", rolls=rolls)
                if time.perf_counter() - last_summary >= flush_every_s:
                    writer.flush()
                    write_summary(False)
                    last_summary = time.perf_counter()
    except KeyboardInterrupt:
        stop = Stop("interrupted", {"time": t, "step": k, "waypoints_reached": wp})
        writer.flush()
        write_summary(False)
        raise
    except BaseException as exc:
        stop = Stop("error", {"time": t, "step": k, "why": f"{type(exc).__name__}: {exc}"})
        writer.flush()
        write_summary(False)
        raise
    try:
        final = writer.close()
        summary = write_summary(True)
        if figures:
            t_fig = time.perf_counter()
            _figures(final, run, out)
            summary["figures_time_s"] = time.perf_counter() - t_fig
            write_json_atomic(out / FILES["summary"], summary)
    except KeyboardInterrupt:
        # Interrupted while closing (check, figures): every frame is saved, but the run did
        # not finish; --resume redoes the closing.
        stop = Stop("interrupted", {"time": t, "step": k, "waypoints_reached": wp, "while": "closing"})
        write_summary(False)
        raise
    return summary


def _sigma_record(ctl: Controller, sigma: float | None, positions: np.ndarray) -> dict[str, Any]:
    """``sigma_min`` of a frame (the step's, at the start of the step into it; computed at
    the frame when the step gives none), recorded when the run keeps it above ``--min-sigma``."""
    if ctl.options.min_sigma is None:
        return {}
    return {"sigma_min": np.float64(_sigma_at(ctl, positions) if sigma is None else sigma)}


def _sigma_at(ctl: Controller, positions: np.ndarray) -> float:
    """Smallest singular value of ``H = [R; C]`` with the contacts of ``positions`` held."""
    from ..kinematics import rigidity_matrix
    from ..step.sigma import held_rows, sigma_min

    A_eq, _ = ctl.equalities(positions, contact_vertices(positions, ctl.terrain), None, 0.0)
    R = rigidity_matrix(positions, ctl.robot.edges)
    return float(sigma_min(sp.vstack([R, held_rows(A_eq, R.shape[1])], format="csr"))[0])


def _run_config(robot: Robot, path: WaypointPath, options: LocomotionOptions, terrain: Any) -> dict[str, Any]:
    from ..robot_io import robot_to_dict

    return {
        "version": _RUN_VERSION,
        "robot": robot_to_dict(robot),
        "path": {"name": path.name, "waypoints": path.waypoints.tolist(), "start": path.start.tolist()},
        "options": options.to_dict(),
        "terrain": None if terrain is None else terrain.to_spec(),
    }


def run_locomotion(
    robot: Robot,
    path: WaypointPath | Callable[[np.ndarray], WaypointPath],
    options: LocomotionOptions,
    out: str | Path,
    *,
    terrain: Any = None,
    progress: bool = False,
    figures: bool = True,
    check: bool = True,
    flush_every_s: float = 1.0,
) -> dict[str, Any]:
    """Run the centre-of-mass controller along ``path`` and write the run directory ``out``.

    Parameters
    ----------
    robot : Robot
    path : WaypointPath, or a function of the start's centre of mass ``(3,)`` returning one
        (a built-in path is placed relative to the start, which depends on the terrain).
    options : LocomotionOptions
    out : path
        The run directory (created; an existing run in it is overwritten).
    terrain : Terrain or None
    progress : bool
        Show a progress bar on stderr (only when it is a terminal).
    figures, check : bool
        Draw the figures / run the independent checker at the end.

    Returns
    -------
    dict
        The summary (also in ``out/summary.json``).

    Raises
    ------
    InputError
        A bad option. ``KeyboardInterrupt`` (SIGINT or SIGTERM) after the files are saved.
    """
    from ..constraints import ConstraintOptions
    from ..kinematics import centre_of_mass
    from ..preflight import require_controllable, require_feasible_start
    from ..trajectory import TrajectoryWriter

    options.check(robot)
    start = place_robot(robot, terrain)
    # Refuse, before anything is written, a start the controller could not leave safely.
    require_controllable(robot, start)
    require_feasible_start(robot, start, ConstraintOptions(terrain=terrain))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for name in FILES.values():  # a previous run's files must not pass for this one's
        (out / name).unlink(missing_ok=True)
    with sigterm_as_interrupt():
        if callable(path):
            path = path(centre_of_mass(start, robot.masses))
        ctl = Controller(robot, path, options, terrain)
        if options.min_sigma is not None and (sigma0 := _sigma_at(ctl, start)) < options.min_sigma:
            raise InputError(
                f"--min-sigma {options.min_sigma:g}: the start's smallest singular value of H is already "
                f"{sigma0:.4g}; give a value below it"
            )
        run = _run_config(robot, path, options, terrain)
        write_json_atomic(out / FILES["run"], run)
        static = {"waypoints": path.waypoints, "path_start": path.start}
        if terrain is not None:
            static["terrain"] = terrain
        writer = TrajectoryWriter(
            out / FILES["trajectory"], robot, task="locomotion", static=static, flush_every_s=_NEVER
        )
        writer.append(
            0.0,
            start,
            contacts=contact_mask(robot.n_vertices, contact_vertices(start, terrain)),
            rolled=False,
            **_frame_state(waypoint=0, rstate=RecoveryState(), rolls=0, level=-1, clearance=clearance_at(robot, start)),
            **_sigma_record(ctl, None, start),
        )
        writer.flush()
        return _loop(
            ctl,
            writer,
            out,
            run,
            progress=progress,
            figures=figures,
            check=check,
            wall_before=0.0,
            flush_every_s=flush_every_s,
        )


def resume_locomotion(
    out: str | Path, *, progress: bool = False, figures: bool = True, check: bool = True, flush_every_s: float = 1.0
) -> dict[str, Any]:
    """Continue the run saved in ``out`` from its last saved frame (a finished run is left as is).

    Raises
    ------
    InputError
        ``out`` holds no run (``run.json`` or ``trajectory.npz`` missing or malformed).
    """
    from ..robot_io import robot_from_dict
    from ..terrain import terrain_from_spec
    from ..trajectory import TrajectoryWriter

    out = Path(out)
    run_file, traj_file = out / FILES["run"], out / FILES["trajectory"]
    if not run_file.is_file() or not traj_file.is_file():
        raise InputError(
            f"--resume {out}: not a locomotion run directory (needs {FILES['run']} and {FILES['trajectory']})"
        )
    try:
        run = json.loads(run_file.read_text(encoding="utf-8"))
        if isinstance(run, dict) and "target" in run and "path" not in run:
            raise InputError(f"a morph run, not a locomotion run: continue it with `larkit morph --resume {out}`")
        if run.get("version") != _RUN_VERSION:
            raise InputError(f"unsupported version {run.get('version')!r}")
        robot = robot_from_dict(run["robot"])
        path = WaypointPath(
            run["path"]["name"], np.asarray(run["path"]["waypoints"], float), np.asarray(run["path"]["start"], float)
        )
        options = LocomotionOptions(**run["options"])
        terrain = None if run["terrain"] is None else terrain_from_spec(run["terrain"])
    except (json.JSONDecodeError, KeyError, TypeError, InputError) as exc:
        raise InputError(f"{run_file}: cannot resume from it ({type(exc).__name__}: {exc})") from None
    summary_file = out / FILES["summary"]
    previous: dict[str, Any] = {}
    if summary_file.is_file():
        with contextlib.suppress(json.JSONDecodeError):
            previous = json.loads(summary_file.read_text(encoding="utf-8"))
    if previous.get("complete"):
        return previous
    writer = TrajectoryWriter.resume(traj_file, robot, flush_every_s=_NEVER)
    missing = [k for k in _STATE_KEYS if k not in writer.trajectory().extra]
    if missing:
        raise InputError(f"{traj_file}: no controller state ({missing[0]}) in it: not written by larkit locomote")
    ctl = Controller(robot, path, options, terrain)
    with sigterm_as_interrupt():
        return _loop(
            ctl,
            writer,
            out,
            run,
            progress=progress,
            figures=figures,
            check=check,
            wall_before=float(previous.get("wall_time_s") or 0.0),
            flush_every_s=flush_every_s,
        )
