"""What a morph run folder holds of its own: run.json, the summary, the figures.

The folder itself (layout, flushing, SIGINT/SIGTERM, closing, resume) is written by the
shared driver :mod:`larkit.rundir`; this module gives it a :class:`MorphTask`.
``DIR/trajectory.npz`` holds static ``target_points`` and ``faces`` and per-frame
``iteration``, ``energy``, ``energy_dist``, ``energy_spring``, ``kappa``, ``chamfer``,
``hausdorff``. The loop's state is its last frame, so a resumed morph gives the
trajectory of an uninterrupted run, bit for bit. Figures: Fig. 7 snapshots, energy and
distances per iteration.
"""

from __future__ import annotations

import time
from collections.abc import Generator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..frames import Frame, Stop
from ..guards import guards_summary
from ..model import Robot
from .morph import Morpher, MorphOptions, iterate
from .setup import PLACEMENTS, Setup, prepare, prepare_target, start_frame
from .targets import DEFAULT_TARGET_POINTS

__all__ = ["FILES", "PLACEMENTS", "MorphTask", "prepare_target", "resume_morph", "run_morph"]

FILES = {
    "trajectory": "trajectory.npz",
    "summary": "summary.json",
    "run": "run.json",
    "snapshots": "fig7_snapshots.png",
    "history": "morph_history.png",
}
#: Per-frame records a morph trajectory must hold to go on from.
STATE_KEYS = ("iteration", "energy", "energy_dist", "energy_spring", "kappa", "chamfer", "hausdorff")


def _summary(
    traj: Any, run: dict[str, Any], stop: Stop | None, *, complete: bool, wall: float, step_ms: list
) -> dict[str, Any]:
    x = traj.extra
    s: dict[str, Any] = {
        "complete": complete,
        "converged": bool(stop is not None and stop.reason == "converged"),
        "stop_reason": stop.reason if stop else "running",
        "stop": stop.details if stop else {},
        "robot": traj.robot_name,
        "target": run["target"]["spec"],
        "placement": run["target"]["placement"],
        "target_info": run["target"],
        "n_target_points": len(traj.target_points),
        "n_outer_vertices": len(np.unique(traj.faces)),
        "n_faces": len(traj.faces),
        "iterations": int(x["iteration"][-1]),
        "time_s": float(traj.time[-1]),
        "energy_initial": float(x["energy"][0]),
        "energy_final": float(x["energy"][-1]),
        "chamfer_initial": float(x["chamfer"][0]),
        "hausdorff_initial": float(x["hausdorff"][0]),
        "chamfer_distance": float(x["chamfer"][-1]),
        "hausdorff_distance": float(x["hausdorff"][-1]),
        "max_constraint_violation": None,
        "check_ok": None,
        "step_time_median_ms": float(np.median(step_ms)) if step_ms else None,
        "wall_time_s": wall,
        "options": run["options"],
        "guards": guards_summary(run["options"]),
        "files": dict(FILES),
    }
    opts = run["options"]
    if opts.get("force_limits") or traj.limits().has_force_parameters:
        from ..statics.history import run_force_keys

        s["force_limits"] = bool(opts.get("force_limits"))
        s.update(run_force_keys(traj, traj.robot(0), opts.get("mu", 0.5), opts.get("contact_model", "pinned")))
    return s


class MorphTask:
    """A morph for the driver :mod:`larkit.rundir` (see its :class:`~larkit.rundir.Task`)."""

    kind = "morph"
    files = FILES
    state_keys: tuple[str, ...] = STATE_KEYS
    summary_steps_key = "iterations"

    def __init__(self, robot: Robot, morpher: Morpher, run: dict[str, Any], *, wall_before: float = 0.0) -> None:
        self.robot, self.morpher, self.run, self.wall_before = robot, morpher, run, wall_before

    @classmethod
    def new(cls, setup: Setup, *, wall_before: float = 0.0) -> MorphTask:
        from ..robot_io import robot_to_dict
        from ..rundir import RUN_VERSION

        run = {
            "version": RUN_VERSION,
            "robot": robot_to_dict(setup.robot),
            "target": setup.info,
            "options": setup.options.to_dict(),
        }
        return cls(setup.robot, setup.morpher, run, wall_before=wall_before)

    @classmethod
    def from_run(cls, run: dict[str, Any], traj: Any) -> MorphTask:
        """The task a ``run.json`` describes, with the target and mesh of its trajectory."""
        from ..robot_io import robot_from_dict

        robot = robot_from_dict(run["robot"])
        if not isinstance(run["options"], dict):
            raise InputError("'options' must be an object")
        options = MorphOptions.from_dict(run["options"])
        target = run["target"]
        if not isinstance(target, dict) or not isinstance(target["spec"], str) or target["placement"] not in PLACEMENTS:
            raise InputError("'target' must be an object with a 'spec' and a 'placement' (paper or aligned)")
        if traj.target_points is None or traj.faces is None:
            raise InputError("its trajectory has no target_points or faces")
        if traj.faces.size and not (0 <= traj.faces.min() and traj.faces.max() < robot.n_vertices):
            raise InputError("its trajectory's faces name vertices the robot does not have")
        return cls(robot, Morpher(robot, traj.target_points, traj.faces, options), run)

    def static(self) -> dict[str, Any]:
        static: dict[str, Any] = {"target_points": self.morpher.target, "faces": self.morpher.faces}
        options = self.morpher.options
        if options.force_limits or self.robot.limits.has_force_parameters:
            static["mu"] = options.mu
        return static

    def first_frame(self) -> Frame:
        return start_frame(self.morpher)

    def steps(self, traj: Any) -> Generator[Frame, None, Stop]:
        x = traj.extra
        energies = [float(e) for e in x["energy"]]
        return iterate(self.morpher, traj.positions[-1].copy(), float(traj.time[-1]), int(x["iteration"][-1]), energies)

    def where(self, traj: Any) -> dict[str, Any]:
        return {"iteration": int(traj.extra["iteration"][-1])}

    def summary(
        self, traj: Any, stop: Stop | None, *, complete: bool, step_times: list[float], wall_time_s: float
    ) -> dict[str, Any]:
        ms = [1e3 * s for s in step_times]
        return _summary(traj, self.run, stop, complete=complete, wall=wall_time_s, step_ms=ms)

    def figures(self, traj: Any, out: Path) -> None:
        from ..outputs.run_figures import morph_figures

        morph_figures(traj, out, FILES)

    def postfix(self, frame: Frame) -> dict[str, Any] | None:
        return {"E": f"{float(frame.records['energy']):.4g}"}

    def progress(self, traj: Any) -> dict[str, Any]:
        it = int(traj.extra["iteration"][-1])
        return {
            "total": self.morpher.options.iterations,
            "initial": it,
            "desc": f"morph {self.run['target']['spec']}",
            "unit": "it",
        }


def run_morph(
    robot: Robot,
    target: str,
    options: MorphOptions,
    out: str | Path,
    *,
    placement: str = "paper",
    scale: float | None = None,
    n_points: int = DEFAULT_TARGET_POINTS,
    seed: int = 0,
    progress: bool = False,
    figures: bool = True,
    check: bool = True,
    flush_every_s: float = 1.0,
) -> dict[str, Any]:
    """Morph ``robot`` to ``target`` and write the run directory ``out``.

    The options-object form of :func:`larkit.morph` with ``out`` (kept for scripts that
    build a :class:`MorphOptions`).

    Returns
    -------
    summary : dict
        As written to ``summary.json``.
    """
    from ..rundir import execute

    t0 = time.perf_counter()
    opts = options.check().to_dict()
    descent = "scaled" if opts.pop("scaled") else "gradient"
    setup = prepare(
        robot, target=target, placement=placement, scale=scale, points=n_points, seed=seed, descent=descent, **opts
    )
    task = MorphTask.new(setup, wall_before=time.perf_counter() - t0)
    return execute(task, out, progress=progress, figures=figures, check=check, flush_every_s=flush_every_s)[1]


def resume_morph(
    out: str | Path, *, progress: bool = False, figures: bool = True, check: bool = True, flush_every_s: float = 1.0
) -> dict[str, Any]:
    """Continue the morph saved in ``out`` from its last saved frame (a finished run is left as is).

    Raises
    ------
    InputError
        ``out`` holds no morph run, or a damaged one (see :func:`larkit.rundir.open_run`).
    """
    from ..rundir import resume

    return resume(out, kind="morph", progress=progress, figures=figures, check=check, flush_every_s=flush_every_s)[1]
