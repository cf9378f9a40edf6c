"""The Python API: a locomotion run or a morph in memory, or into a run folder.

``larkit.locomote(...)`` and ``larkit.morph(...)`` take the options of the CLI's
``larkit locomote`` / ``larkit morph`` as keyword arguments (``--max-steps`` is
``max_steps``, ``--no-recovery`` is ``recovery=False``, ``--quiet`` is the default
``progress=False``, ``--no-figures`` is ``figures=False``). Without ``out`` they write,
draw and print nothing and return a :class:`Run`; with ``out`` they write the run folder
as they go, as the CLI does (the CLI calls them). The trajectory is the same, bit for
bit, either way. See ``docs/api.md``.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .model import Robot
from .tolerances import TOL

__all__ = ["Run", "locomote", "morph", "resume"]


@dataclass
class Run:
    """A finished (or stopped) run.

    Attributes
    ----------
    trajectory : larkit.Trajectory
        The arrays the CLI writes to ``trajectory.npz``.
    summary : dict
        The keys of ``summary.json`` (see docs/locomotion.md, docs/morphing.md).
    run : dict
        The content of ``run.json``: everything the run depends on.
    kind : str
        ``"locomotion"`` or ``"morph"``.
    out : Path or None
        The run folder it was written to, if any.
    """

    trajectory: Any
    summary: dict[str, Any]
    run: dict[str, Any]
    kind: str
    out: Path | None = None

    @property
    def ok(self) -> bool:
        """The run ended as asked (completed / converged or at its iteration limit) and passed the check."""
        s = self.summary
        done = s.get("completed") if self.kind == "locomotion" else s["stop_reason"] in ("converged", "iteration_limit")
        return bool(done) and s.get("check_ok") is not False

    def save(self, out: str | Path, *, figures: bool = False) -> Path:
        """Write the run folder the CLI writes (``run.json``, ``trajectory.npz``, ``summary.json``;
        the figures only when asked) and return its path. Files of a previous run in it are removed."""
        from .rundir import TASKS, _clean, _folder, _task_class
        from .runio import write_json_atomic
        from .trajectory import save_trajectory

        folder = _folder(out)
        _clean(folder)
        write_json_atomic(folder / "run.json", self.run)
        save_trajectory(self.trajectory, folder / "trajectory.npz")
        summary = dict(self.summary)
        if figures:
            task = _task_class(TASKS[self.kind]).from_run(self.run, self.trajectory)
            t0 = time.perf_counter()
            task.figures(self.trajectory, folder)
            summary["figures_time_s"] = time.perf_counter() - t0
        write_json_atomic(folder / "summary.json", summary)
        return folder


def locomote(
    robot: Robot | str,
    *,
    path: Any = "s-curve",
    cost: Any = "formation",
    dt: float = 0.1,
    speed: float = 0.2,
    max_steps: int = 3000,
    waypoint_tol: float = 0.02,
    recovery: bool = True,
    terrain: Any = "flat",
    fail_actuator: int | str | None = None,
    fail_time: float = 0.0,
    min_sigma: float | None = TOL.sound_sigma,
    force_limits: bool | None = None,
    mu: float = 0.5,
    contact_model: str = "pinned",
    out: str | Path | None = None,
    progress: bool = False,
    check: bool = True,
    figures: bool = True,
    flush_every_s: float = 1.0,
) -> Run:
    """Drive a robot's centre of mass along waypoints, rolling when it tips (paper section IV).

    Parameters
    ----------
    robot : Robot, str or path
        A Robot, a built-in robot name or a robot file.
    path : str, WaypointPath, array_like (w, 2) or callable
        ``"s-curve"`` (the paper's S, relative to the start), a CSV/JSON waypoint file,
        waypoints x, y (m, absolute), or a function of the start's centre of mass.
    cost : str or Objective
        ``"min-rate"`` (eq. 14), ``"sparse"`` (L1) or ``"formation"`` (eq. 17), or an
        objective of your own (:class:`larkit.objectives.Objective`; in memory only: its
        folder could not be resumed).
    dt, speed : float
        Time step (s) and centre-of-mass speed (m/s).
    max_steps : int
    waypoint_tol : float
        A waypoint is reached within this distance (m).
    recovery : bool
        False: stop at the first infeasible step (the paper; the CLI's ``--no-recovery``).
    terrain : str or Terrain
        ``"flat"``, ``"slope:DEG"``, ``"step:H"`` or a Terrain.
    fail_actuator : int, str or None
        An actuator that locks at its length from ``fail_time`` (s) on; ``"K@T"`` as the CLI.
    min_sigma : float or None
        The sound guard (docs/soundness.md): keep the smallest singular value of ``H = [R;
        C]`` and the robot's own rigidity (R's (3n-6)-th) at or above this at every frame.
        Default ``TOL.sound_sigma`` (0.002, the sound default); 0 or None: off, the paper's
        controller.
    force_limits : bool or None
        Keep every frame statically feasible (docs/statics.md): the robot's force limits,
        the friction cone of ``mu``, contacts that push. None (default): on exactly when
        the robot has force parameters; False: off (the CLI's ``--no-force-limits``).
    mu : float
        Friction coefficient between the joints and the ground.
    contact_model : str
        ``"pinned"`` or ``"unilateral"`` (contacts that would pull lift off).
    out : path or None
        Write the run folder as it goes (crash-safe, resumable); None: in memory only.
    progress : bool
        A progress bar on stderr (when it is a terminal).
    check : bool
        Run the independent checker at the end (``summary["check_ok"]``).
    figures : bool
        Draw the figures into ``out`` (ignored without ``out``; see :meth:`Run.save`).
    flush_every_s : float
        With ``out``: rewrite the trajectory and summary at least this often (s).

    Returns
    -------
    Run

    Raises
    ------
    InputError
        A bad option; ``InfeasibleStartError`` / ``NotRigidError`` for a start the
        controller cannot leave.
    """
    from .locomotion.rundir import LocomotionTask
    from .locomotion.setup import prepare
    from .rundir import execute
    from .runio import sigterm_as_interrupt

    if out is not None and not isinstance(cost, str):
        raise InputError("cost: an objective of your own runs in memory only (out=None): its folder could not resume")
    with sigterm_as_interrupt() if out is not None else contextlib.nullcontext():
        setup = prepare(
            robot,
            path=path,
            cost=cost,
            dt=dt,
            speed=speed,
            max_steps=max_steps,
            waypoint_tol=waypoint_tol,
            recovery=recovery,
            terrain=terrain,
            fail_actuator=fail_actuator,
            fail_time=fail_time,
            min_sigma=min_sigma,
            force_limits=force_limits,
            mu=mu,
            contact_model=contact_model,
        )
        task = LocomotionTask.new(setup)
        traj, summary = execute(task, out, progress=progress, figures=figures, check=check, flush_every_s=flush_every_s)
    return Run(traj, summary, task.run, "locomotion", None if out is None else Path(out))


def morph(
    robot: Robot | str,
    *,
    target: str | np.ndarray,
    placement: str = "paper",
    scale: float | None = None,
    iterations: int = 300,
    dt: float = 0.1,
    kappa: float = 0.05,
    kappa_final: float | None = None,
    descent: str = "gradient",
    points: int = 2000,
    seed: int = 0,
    min_sigma: float | None = TOL.sound_sigma,
    force_limits: bool | None = None,
    mu: float = 0.5,
    contact_model: str = "pinned",
    out: str | Path | None = None,
    progress: bool = False,
    check: bool = True,
    figures: bool = True,
    flush_every_s: float = 1.0,
    **options: Any,
) -> Run:
    """Morph a robot's outer surface to a target shape (paper section V, Fig. 7).

    Parameters
    ----------
    robot : Robot, str or path
    target : str or ndarray (k, 3)
        ``"cube"``, ``"l-shape"``, a point-cloud or mesh file, or your own points (m).
    placement : str
        ``"paper"`` (centred over the robot, on the ground, the robot's size) or
        ``"aligned"`` (then an upright similarity ICP onto the robot).
    scale : float or None
        Size factor (aligned: fixes the size).
    iterations : int
    dt : float
        Time step of Algorithm 1 (s).
    kappa, kappa_final : float
        Spring weight of eq. 20; anneal to ``kappa_final`` over 100 iterations.
    descent : str
        ``"gradient"`` (the paper's -grad E) or ``"scaled"`` (per-vertex Gershgorin scaling).
    points, seed : int
        Points sampled from a mesh target, and the sampling seed.
    min_sigma : float or None
        The sound guard: keep the robot's own rigidity (the (3n-6)-th singular value of R)
        at or above this at every frame (docs/soundness.md). Default ``TOL.sound_sigma``;
        0 or None: off (the paper).
    force_limits, mu, contact_model
        As :func:`locomote`; a morph with force limits holds its ground contacts (the
        statics' no-slip assumption).
    out, progress, check, figures, flush_every_s
        As :func:`locomote`.
    **options
        Further :class:`~larkit.morphing.morph.MorphOptions` fields (``gain``, ``tol``,
        ``window``, ``max_move``, ``clearance``, ``projection``, ``anneal_iterations``).

    Returns
    -------
    Run
    """
    from .morphing.rundir import MorphTask
    from .morphing.setup import prepare
    from .rundir import execute
    from .runio import sigterm_as_interrupt

    t0 = time.perf_counter()
    with sigterm_as_interrupt() if out is not None else contextlib.nullcontext():
        setup = prepare(
            robot,
            target=target,
            placement=placement,
            scale=scale,
            points=points,
            seed=seed,
            descent=descent,
            iterations=iterations,
            dt=dt,
            kappa=kappa,
            kappa_final=kappa_final,
            min_sigma=min_sigma,
            force_limits=force_limits,
            mu=mu,
            contact_model=contact_model,
            **options,
        )
        task = MorphTask.new(setup, wall_before=time.perf_counter() - t0)
        traj, summary = execute(task, out, progress=progress, figures=figures, check=check, flush_every_s=flush_every_s)
    return Run(traj, summary, task.run, "morph", None if out is None else Path(out))


def resume(
    out: str | Path, *, kind: str | None = None, progress: bool = False, check: bool = True, figures: bool = True
) -> Run:
    """Continue the run saved in the folder ``out`` from its last saved frame (a finished run as is).

    ``kind`` (``"locomotion"`` or ``"morph"``) refuses a folder of the other task.

    Raises
    ------
    InputError
        ``out`` is no run folder, or a damaged one: one line naming the file.
    """
    import json

    from .rundir import resume as resume_folder

    if kind not in (None, "locomotion", "morph"):
        raise InputError(f"kind: expected 'locomotion' or 'morph', got {kind!r}")
    traj, summary = resume_folder(out, kind=kind, progress=progress, figures=figures, check=check)
    run = json.loads((Path(out) / "run.json").read_text(encoding="utf-8"))
    return Run(traj, summary, run, traj.task, Path(out))
