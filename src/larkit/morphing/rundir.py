"""A morph run in a directory: written as it goes, crash-safe, resumable, deterministic.

``DIR/run.json`` holds what the run depends on (the robot itself, the target's source and
placement, the options), written before the first iteration; ``DIR/trajectory.npz``
(:class:`larkit.trajectory.TrajectoryWriter`; static ``target_points`` and ``faces``,
per-frame ``iteration``, ``energy``, ``energy_dist``, ``energy_spring``, ``kappa``,
``chamfer``, ``hausdorff``) and ``DIR/summary.json`` are rewritten together at least every
``flush_every_s``, the summary marked ``"complete": false`` until the run ends. SIGTERM
is turned into the same clean stop as Ctrl-C. :func:`resume_morph` continues from the last
saved frame; the loop's state is that frame, so the result is the trajectory of an
uninterrupted run, bit for bit. Figures (Fig. 7 snapshots, energy and distances per
iteration) are drawn at the end.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..model import Robot
from ..runio import sigterm_as_interrupt, write_json_atomic
from .morph import Morpher, MorphOptions, Stop, run_loop
from .outer_mesh import outer_mesh
from .placement import align_target
from .targets import DEFAULT_TARGET_POINTS, load_target, place_target

__all__ = ["FILES", "PLACEMENTS", "prepare_target", "resume_morph", "run_morph"]

FILES = {
    "trajectory": "trajectory.npz",
    "summary": "summary.json",
    "run": "run.json",
    "snapshots": "fig7_snapshots.png",
    "history": "morph_history.png",
}
PLACEMENTS = ("paper", "aligned")
_RUN_VERSION = 1
_NEVER = 1e18  # the writer's own timer is off: the loop flushes trajectory and summary together


def prepare_target(
    robot: Robot,
    spec: str,
    faces: np.ndarray,
    *,
    placement: str = "paper",
    scale: float | None = None,
    n_points: int = DEFAULT_TARGET_POINTS,
    seed: int = 0,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Load and place a target next to the robot.

    ``"paper"``: :func:`~larkit.morphing.targets.place_target` (bounding diagonal equal to
    the robot's times ``scale``, centred over the robot, resting on the ground).
    ``"aligned"``: that, then the upright similarity ICP of
    :func:`~larkit.morphing.placement.align_target`, which also fits the size unless
    ``scale`` is given.

    Returns
    -------
    points : ndarray, shape (k, 3)
    info : dict
        How the target was made (for ``run.json`` and the summary).
    """
    if placement not in PLACEMENTS:
        raise InputError(f"--placement {placement!r}: expected one of {', '.join(PLACEMENTS)}")
    raw = load_target(spec, n_points=n_points, seed=seed)
    q = place_target(raw, robot.positions, scale=1.0 if scale is None else scale)
    info: dict[str, Any] = {"spec": str(spec), "n_points": len(q), "seed": seed, "placement": placement, "scale": scale}
    if placement == "aligned":
        q, sim = align_target(q, robot.positions, faces, fix_scale=None if scale is None else 1.0)
        info["similarity"] = {"scale": sim.scale, "yaw_rad": sim.yaw, "translation": sim.translation.tolist()}
    return q, info


def _history(traj: Any) -> dict[str, np.ndarray]:
    x = traj.extra
    return {k: np.asarray(x[k]) for k in ("iteration", "energy", "chamfer", "hausdorff") if k in x}


def _summary(
    traj: Any, run: dict[str, Any], stop: Stop | None, *, complete: bool, wall: float, check: bool, step_ms: list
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
        "files": dict(FILES),
    }
    if check:
        from ..check import check_trajectory

        report = check_trajectory(traj)
        worst = min(report.results, key=lambda r: r.worst)
        s.update(
            max_constraint_violation=max(0.0, -float(worst.worst)),
            check_ok=bool(report.ok),
            worst_constraint=f"{worst.name}: {worst.where}",
        )
    return s


def _go(
    morpher: Morpher,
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
    from tqdm import tqdm

    t_wall = time.perf_counter()
    traj = writer.trajectory()
    energies = [float(e) for e in traj.extra["energy"]]
    stop: Stop | None = None
    step_ms: list[float] = []
    last = [time.perf_counter(), time.perf_counter()]

    def write_summary(complete: bool) -> dict[str, Any]:
        wall = wall_before + time.perf_counter() - t_wall
        s = _summary(
            writer.trajectory(complete=complete),
            run,
            stop,
            complete=complete,
            wall=wall,
            check=check and complete,
            step_ms=step_ms,
        )
        write_json_atomic(out / FILES["summary"], s)
        return s

    start = int(traj.extra["iteration"][-1])
    bar = tqdm(
        total=morpher.options.iterations,
        initial=start,
        desc=f"morph {run['target']['spec']}",
        unit="it",
        file=sys.stderr,
        disable=not (progress and sys.stderr.isatty()),
        dynamic_ncols=True,
    )

    def on_frame(it: int) -> None:
        now = time.perf_counter()
        step_ms.append((now - last[1]) * 1e3)
        last[1] = now
        bar.update(1)
        if it % 10 == 0 and not bar.disable:
            bar.set_postfix(E=f"{energies[-1]:.4g}")
        if now - last[0] >= flush_every_s:
            writer.flush()
            write_summary(False)
            last[0] = time.perf_counter()

    try:
        with bar, sigterm_as_interrupt():
            stop = run_loop(morpher, writer, energies=energies, on_frame=on_frame)
    except KeyboardInterrupt:
        stop = Stop("interrupted", {"iteration": int(writer.trajectory().extra["iteration"][-1])})
        writer.flush()
        write_summary(False)
        raise
    except BaseException as exc:
        stop = Stop("error", {"why": f"{type(exc).__name__}: {exc}"})
        writer.flush()
        write_summary(False)
        raise
    try:
        final = writer.close()
        summary = write_summary(True)
        if figures:
            from ..outputs.figures import plot_morph_history, plot_snapshots

            t_fig = time.perf_counter()
            plot_snapshots(final, out / FILES["snapshots"], n=6)
            plot_morph_history(_history(final), out / FILES["history"])
            summary["figures_time_s"] = time.perf_counter() - t_fig
            write_json_atomic(out / FILES["summary"], summary)
    except KeyboardInterrupt:
        # Interrupted while closing (check, figures): every frame is saved, the run is not
        # finished; --resume redoes the closing.
        stop = Stop("interrupted", {"iteration": int(writer.trajectory().extra["iteration"][-1]), "while": "closing"})
        write_summary(False)
        raise
    return summary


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

    Parameters
    ----------
    robot : Robot
        Starts from its own ``positions`` (which must be feasible).
    target : str
        ``cube``, ``l-shape`` or a point-cloud / mesh file.
    options : MorphOptions
    out : path
        The run directory (created; a run in it is overwritten).
    placement, scale, n_points, seed
        See :func:`prepare_target`.
    progress : bool
        A tqdm bar on stderr (when it is a terminal).
    figures, check : bool
        Draw the figures / run the independent checker at the end.
    flush_every_s : float
        Rewrite the trajectory and summary at least this often (s).

    Returns
    -------
    summary : dict
        As written to ``summary.json``.
    """
    from ..preflight import require_controllable, require_feasible_start
    from ..robot_io import robot_to_dict
    from ..trajectory import TrajectoryWriter

    t0 = time.perf_counter()
    options = options.check()
    require_controllable(robot)
    require_feasible_start(robot)
    if not (math.isfinite(flush_every_s) and flush_every_s >= 0):
        raise InputError(f"flush_every_s: must be >= 0, got {flush_every_s}")
    with sigterm_as_interrupt():  # SIGTERM anywhere in the run: the clean stop of Ctrl-C
        mesh = outer_mesh(robot.positions)
        q, info = prepare_target(
            robot, target, mesh.faces, placement=placement, scale=scale, n_points=n_points, seed=seed
        )
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        for name in ("summary", "trajectory"):
            (out / FILES[name]).unlink(missing_ok=True)
        run = {"version": _RUN_VERSION, "robot": robot_to_dict(robot), "target": info, "options": options.to_dict()}
        write_json_atomic(out / FILES["run"], run)
        morpher = Morpher(robot, q, mesh.faces, options)
        writer = TrajectoryWriter(
            out / FILES["trajectory"],
            robot,
            task="morph",
            static={"target_points": q, "faces": mesh.faces},
            flush_every_s=_NEVER,
        )
        ev = morpher.evaluate(robot.positions, 0)
        writer.append(0.0, robot.positions, **morpher.record(ev, 0))
        writer.flush()
        return _go(
            morpher,
            writer,
            out,
            run,
            progress=progress,
            figures=figures,
            check=check,
            wall_before=time.perf_counter() - t0,
            flush_every_s=flush_every_s,
        )


def resume_morph(
    out: str | Path, *, progress: bool = False, figures: bool = True, check: bool = True, flush_every_s: float = 1.0
) -> dict[str, Any]:
    """Continue the morph saved in ``out`` from its last saved frame.

    Raises
    ------
    InputError
        When ``out`` holds no morph run (or its files are unreadable).
    """
    from ..robot_io import robot_from_dict
    from ..trajectory import TrajectoryWriter, load_trajectory

    out = Path(out)
    run_path = out / FILES["run"]
    if not run_path.is_file():
        raise InputError(f"--resume {out}: no {FILES['run']} (not a morph run directory)")
    try:
        run = json.loads(run_path.read_text(encoding="utf-8"))
        if isinstance(run, dict) and "path" in run and "target" not in run:
            raise InputError(f"--resume {out}: a locomotion run: continue it with `larkit locomote --resume {out}`")
        robot = robot_from_dict(run["robot"])
        options = MorphOptions.from_dict(run["options"])
        run["target"]["spec"]
    except InputError:
        raise
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{run_path}: unreadable run description ({type(exc).__name__}: {exc})") from None
    traj_path = out / FILES["trajectory"]
    if not traj_path.is_file():
        raise InputError(f"--resume {out}: no {FILES['trajectory']}")
    traj = load_trajectory(traj_path)
    if traj.task != "morph" or traj.target_points is None or traj.faces is None or "energy" not in traj.extra:
        raise InputError(f"{traj_path}: not a morph trajectory")
    wall_before = 0.0
    with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
        wall_before = float(json.loads((out / FILES["summary"]).read_text(encoding="utf-8"))["wall_time_s"])
    with sigterm_as_interrupt():
        writer = TrajectoryWriter.resume(traj_path, robot, flush_every_s=_NEVER)
        morpher = Morpher(robot, traj.target_points, traj.faces, options)
        return _go(
            morpher,
            writer,
            out,
            run,
            progress=progress,
            figures=figures,
            check=check,
            wall_before=wall_before,
            flush_every_s=flush_every_s,
        )
