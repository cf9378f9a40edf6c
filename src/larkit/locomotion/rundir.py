"""What a locomotion run folder holds of its own: run.json, the summary, the figures.

The folder itself (layout, flushing, SIGINT/SIGTERM, closing, resume) is written by the
shared driver :mod:`larkit.rundir`; this module gives it a :class:`LocomotionTask`.
``DIR/run.json`` holds everything the run depends on (the robot itself, the waypoints,
the options, the terrain); because the loop's state is stored with every frame, a resumed
run gives the trajectory of an uninterrupted run, bit for bit. Figures: Fig. 3
snapshots, Fig. 4 centre-of-mass path, Fig. 5 constraint history.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..frames import Frame, Stop
from ..guards import guards_summary
from ..model import Robot
from .controller import Controller, LocomotionOptions
from .loop import STATE_KEYS, LoopState, owed_rolls, start_frame, steps
from .paths import WaypointPath, distance_to_polyline
from .setup import Setup, prepare

__all__ = ["FILES", "LocomotionTask", "resume_locomotion", "run_locomotion", "summarize"]

#: Files of a run directory.
FILES = {
    "trajectory": "trajectory.npz",
    "summary": "summary.json",
    "run": "run.json",
    "com_path": "fig4_com_path.png",
    "constraints": "fig5_constraints.png",
    "snapshots": "fig3_snapshots.png",
}


def summarize(
    traj: Any,
    run: dict[str, Any],
    stop: Any,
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
        "steps": T - 1 - int(np.count_nonzero(traj.rolled)) if _rolls_are_frames(traj) else T - 1,
        "rolls": int(np.sum(x["roll_count"])),
        "roll_steps": _roll_steps(traj),
        "recoveries": int(x["ctl_events"][-1]),
        "recovery_steps": int(np.count_nonzero(x["step_level"] > 0)),
        "steps_by_cost": _steps_by_cost(traj, run["options"]["cost"], run["options"].get("min_sigma") is not None),
        "time_s": float(traj.time[-1]),
        "com_path_rms_error_m": float(np.sqrt(np.mean(err**2))),
        "com_path_max_error_m": float(np.max(err)),
        "final_com": traj.com[-1].tolist(),
        "min_clearance_bound_m": float(np.min(x["clearance_bound"])) if "clearance_bound" in x else None,
        "min_sigma": run["options"].get("min_sigma"),
        "sigma_min_lowest": float(np.min(x["sigma_min"])) if "sigma_min" in x else None,
        "sigma_rigidity_lowest": float(np.min(x["sigma_rigidity"])) if "sigma_rigidity" in x else None,
        "guards": guards_summary(run["options"]),
        "max_constraint_violation": None,
        "check_ok": None,
        "step_time_median_ms": float(np.median(step_times) * 1e3) if step_times else None,
        "wall_time_s": wall_time_s,
        "files": dict(FILES),
    }
    opts = run["options"]
    if opts.get("force_limits") or traj.limits().has_force_parameters:
        from ..statics.history import run_force_keys

        summary["force_limits"] = bool(opts.get("force_limits"))
        summary.update(run_force_keys(traj, traj.robot(0), opts.get("mu", 0.5), opts.get("contact_model", "pinned")))
    if check:
        from ..rundir import worst_constraint

        summary.update(worst_constraint(traj))
    return summary


def _steps_by_cost(traj: Any, cost: str, guarded: bool = False) -> dict[str, int]:
    """How many commanded steps used each objective: recovery levels switch to the
    formation cost and to the nominal shape (``recovery.LEVELS``; with the sound guard
    ``sound_recovery.SOUND_LEVELS``, whose level 3 raises sigma)."""
    from .sound_recovery import ladder

    LEVELS = ladder(guarded)[0]

    level = np.asarray(traj.extra["step_level"])[1:]
    if _rolls_are_frames(traj):
        level = level[~np.asarray(traj.rolled, dtype=bool)[1:]]
    out: dict[str, int] = {}
    for lv, count in zip(*np.unique(level, return_counts=True), strict=True):
        if 0 <= lv < len(LEVELS):
            name = cost if LEVELS[int(lv)].objective == "cost" else LEVELS[int(lv)].objective
            out[name] = out.get(name, 0) + int(count)
    return out


def _rolls_are_frames(traj: Any) -> bool:
    """Format 2: each roll is a frame of its own, after the commanded step's frame."""
    return int(getattr(traj, "format_version", 1)) >= 2


def _roll_steps(traj: Any) -> int:
    """Commanded steps that ended in a roll."""
    r = np.asarray(traj.rolled, dtype=bool)
    if not _rolls_are_frames(traj):
        return int(np.count_nonzero(r))
    return int(np.count_nonzero(r[1:] & ~r[:-1]))


def _figures(traj: Any, run: dict[str, Any], out: Path) -> None:
    from ..outputs.run_figures import locomotion_figures

    locomotion_figures(traj, run, out, FILES)


def _run_config(setup: Setup) -> dict[str, Any]:
    from ..robot_io import robot_to_dict
    from ..rundir import RUN_VERSION

    path, terrain = setup.path, setup.terrain
    return {
        "version": RUN_VERSION,
        "robot": robot_to_dict(setup.robot),
        "path": {"name": path.name, "waypoints": path.waypoints.tolist(), "start": path.start.tolist()},
        "options": setup.options.to_dict(),
        "terrain": None if terrain is None else terrain.to_spec(),
    }


def _finite(value: Any, shape: tuple[int | None, ...], what: str) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape, strict=True)):
        raise InputError(f"{what}: expected shape {shape}, got {a.shape}")
    if a.size == 0 or not np.all(np.isfinite(a)):
        raise InputError(f"{what}: must be finite and not empty")
    return a


class LocomotionTask:
    """A locomotion run for the driver :mod:`larkit.rundir` (see its :class:`~larkit.rundir.Task`)."""

    kind = "locomotion"
    files = FILES
    state_keys: tuple[str, ...] = STATE_KEYS
    #: The summary's count of frames after the first (a trajectory must have at least as many).
    summary_steps_key = "steps"

    def __init__(self, setup: Setup, run: dict[str, Any]) -> None:
        self.setup, self.run = setup, run
        self.robot: Robot = setup.robot
        self.ctl: Controller = setup.controller
        self.wall_before = 0.0

    @classmethod
    def new(cls, setup: Setup) -> LocomotionTask:
        return cls(setup, _run_config(setup))

    @classmethod
    def from_run(cls, run: dict[str, Any], traj: Any) -> LocomotionTask:
        """The task a ``run.json`` describes (raises KeyError, TypeError, ValueError, InputError)."""
        from ..robot_io import robot_from_dict
        from ..terrain import terrain_from_spec

        robot = robot_from_dict(run["robot"])
        p = run["path"]
        if not isinstance(p, dict) or not isinstance(p["name"], str):
            raise InputError("'path' must be an object with a 'name'")
        path = WaypointPath(
            p["name"], _finite(p["waypoints"], (None, 2), "'waypoints'"), _finite(p["start"], (2,), "'start'")
        )
        given = run["options"]
        if not isinstance(given, dict):
            raise InputError("'options' must be an object")
        # Every option is written by larkit: a missing one is damage, except those added after
        # run folders existed (min_sigma, the force options), which take their defaults.
        later = ("min_sigma", "force_limits", "mu", "contact_model")
        missing = [f for f in LocomotionOptions.__dataclass_fields__ if f not in given and f not in later]
        if missing:
            raise InputError(f"'options' lacks {missing[0]!r}")
        options = LocomotionOptions(**given)
        options.check(robot)
        if not isinstance(options.recovery, bool):
            raise InputError(f"'recovery' must be true or false, got {options.recovery!r}")
        run = {**run, "options": options.to_dict()}
        terrain = None if run["terrain"] is None else terrain_from_spec(run["terrain"])
        ctl = Controller(robot, path, options, terrain)
        return cls(Setup(robot, path, options, terrain, traj.positions[0], ctl), run)

    def static(self) -> dict[str, Any]:
        path = self.setup.path
        static: dict[str, Any] = {"waypoints": path.waypoints, "path_start": path.start}
        if self.setup.options.force_limits or self.setup.robot.limits.has_force_parameters:
            static["mu"] = self.setup.options.mu
        if self.setup.terrain is not None:
            static["terrain"] = self.setup.terrain
        return static

    def first_frame(self) -> Frame:
        return start_frame(self.ctl, self.setup.start)

    def steps(self, traj: Any) -> Generator[Frame, None, Stop]:
        self.ctl.restore_fault(traj.time, traj.lengths)
        return steps(self.ctl, LoopState.of(traj), owed_rolls(self.ctl, traj))

    def where(self, traj: Any) -> dict[str, Any]:
        return {
            "time": float(traj.time[-1]),
            "step": traj.n_frames - 1 - (int(np.count_nonzero(traj.rolled)) if _rolls_are_frames(traj) else 0),
            "waypoints_reached": int(traj.extra["ctl_waypoint"][-1]),
        }

    def summary(
        self, traj: Any, stop: Stop | None, *, complete: bool, step_times: list[float], wall_time_s: float
    ) -> dict[str, Any]:
        return summarize(
            traj, self.run, stop, complete=complete, step_times=step_times, wall_time_s=wall_time_s, check=False
        )

    def figures(self, traj: Any, out: Path) -> None:
        _figures(traj, self.run, out)

    def postfix(self, frame: Frame) -> dict[str, Any] | None:
        wp = int(frame.records["ctl_waypoint"])
        return {"waypoint": f"{wp}/{len(self.setup.path.waypoints)}"}

    def progress(self, traj: Any) -> dict[str, Any]:
        cost = self.setup.options.cost
        return {
            "total": self.setup.options.max_steps,
            "initial": traj.n_frames - 1,
            "desc": f"locomote {cost}",
            "unit": "step",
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

    The options-object form of :func:`larkit.locomote` with ``out`` (kept for scripts
    that build a :class:`LocomotionOptions`).

    Parameters
    ----------
    robot : Robot
    path : WaypointPath, or a function of the start's centre of mass ``(3,)`` returning one.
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
    """
    from ..rundir import execute

    setup = prepare(robot, path=path, terrain=terrain, **options.to_dict())
    return execute(
        LocomotionTask.new(setup), out, progress=progress, figures=figures, check=check, flush_every_s=flush_every_s
    )[1]


def resume_locomotion(
    out: str | Path, *, progress: bool = False, figures: bool = True, check: bool = True, flush_every_s: float = 1.0
) -> dict[str, Any]:
    """Continue the locomotion run saved in ``out`` from its last saved frame (a finished run is left as is).

    Raises
    ------
    InputError
        ``out`` holds no locomotion run, or a damaged one (see :func:`larkit.rundir.open_run`).
    """
    from ..rundir import resume

    return resume(out, kind="locomotion", progress=progress, figures=figures, check=check, flush_every_s=flush_every_s)[
        1
    ]
