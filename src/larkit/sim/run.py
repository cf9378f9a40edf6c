"""``simulate``: replay a trajectory in MuJoCo and certify it (``simulated.npz``, ``physics.json``, a figure).

The simulated robot is written as a trajectory (``docs/trajectory-format.md``) with
these extra per-frame keys: ``plan_frame`` (the planned frame recorded, -1 while
settling), ``plan_time`` (s), ``tendon_tension`` (m,) N, ``contact_force`` (n, 3) N,
``kinetic_energy`` J. Frames are written as they come (at most every second), so an
interrupted replay keeps every frame simulated; ``physics.json`` then says
``"complete": false``.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..runio import sigterm_as_interrupt, write_json_atomic
from ..trajectory import Trajectory, TrajectoryWriter
from .metrics import MetricOptions, physics_metrics
from .mjcf import SimParams
from .replay import build, replay

__all__ = ["SimulateOptions", "check_trajectory_for_sim", "simulate"]


@dataclass(frozen=True)
class SimulateOptions:
    """What :func:`simulate` does.

    Attributes
    ----------
    mu : float
        Ground friction coefficient (>= 0).
    speed_factor : float
        > 0; the plan runs F times faster.
    settle_s : float
        Seconds of simulated time the last lengths are held after the last frame.
    params : SimParams
    metrics : MetricOptions
    figure : bool
        Draw ``physics.png``.
    """

    mu: float = 0.5
    speed_factor: float = 1.0
    settle_s: float = 2.0
    params: SimParams = field(default_factory=SimParams)
    metrics: MetricOptions = field(default_factory=MetricOptions)
    figure: bool = True

    def check(self) -> SimulateOptions:
        if not (isinstance(self.mu, (int, float)) and math.isfinite(self.mu) and self.mu >= 0):
            raise InputError(f"--mu: the friction coefficient must be a number >= 0, got {self.mu}")
        if not (
            isinstance(self.speed_factor, (int, float)) and math.isfinite(self.speed_factor) and self.speed_factor > 0
        ):
            raise InputError(f"--speed-factor: must be a number > 0, got {self.speed_factor}")
        if not (math.isfinite(self.settle_s) and self.settle_s >= 0):
            raise InputError(f"--settle: must be a time >= 0 s, got {self.settle_s}")
        self.params.check()
        return self


def check_trajectory_for_sim(traj: Trajectory, where: str = "trajectory") -> np.ndarray:
    """The planned lengths (T, m) that a replay plays; raises InputError when there are none."""
    if traj.lengths is None:
        raise InputError(f"{where}: key 'lengths' missing: simulate plays the recorded actuator lengths L(t)")
    if traj.n_edges == 0:
        raise InputError(f"{where}: key 'edges': a robot without actuators cannot be simulated")
    return np.asarray(traj.lengths, dtype=np.float64)


def _heights(positions: np.ndarray, terrain: Any) -> np.ndarray:
    from ..locomotion.contacts import height_above_ground

    return np.stack([height_above_ground(p, terrain) for p in positions])


def simulate(
    traj: Trajectory,
    out: str | Path | None = None,
    options: SimulateOptions | None = None,
    *,
    where: str = "trajectory",
    progress: Any = None,
) -> dict[str, Any]:
    """Replay ``traj`` in MuJoCo; return (and write to ``out``) the physics certificate.

    Parameters
    ----------
    traj : Trajectory
        Needs ``lengths``; contacts are taken from ``contacts`` when recorded, else from
        the planned heights.
    out : folder or None
        Writes ``simulated.npz``, ``physics.json`` and ``physics.png`` there.
    options : SimulateOptions

    Returns
    -------
    dict
        ``physics.json``'s content (see :func:`larkit.sim.metrics.physics_metrics`) with
        ``sim_time_s``, ``wall_time_s``, ``complete`` and, when ``out`` is given, ``files``.
    """
    from ..check import check_trajectory

    opts = (options or SimulateOptions()).check()
    L = check_trajectory_for_sim(traj, where)
    terrain = traj.terrain_model()
    limits = traj.limits()
    sm = build(
        traj.positions[0],
        traj.edges,
        limits,
        traj.masses,
        mu=opts.mu,
        terrain=terrain,
        params=opts.params,
        path_extent=traj.positions.reshape(-1, 3),
    )
    folder = Path(out) if out is not None else None
    writer = None
    if folder is not None:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"--out {folder}: cannot create the folder ({exc.strerror})") from None
        static = {"terrain": traj.terrain} if traj.terrain is not None else {}
        writer = TrajectoryWriter(folder / "simulated.npz", traj.robot(0), task="simulate", static=static)
    rows: dict[str, list[Any]] = {k: [] for k in ("time", "plan_frame", "positions", "tension", "cf", "ke", "kemax")}
    complete = False
    wall0 = _time.perf_counter()
    with sigterm_as_interrupt():  # SIGTERM ends the replay like Ctrl-C: every frame so far is kept
        try:
            for f in replay(sm, traj.time, L, speed_factor=opts.speed_factor, settle_s=opts.settle_s):
                rows["time"].append(f.time)
                rows["plan_frame"].append(f.plan_frame)
                rows["positions"].append(f.positions)
                rows["tension"].append(f.tension)
                rows["cf"].append(f.contact_force)
                rows["ke"].append(f.kinetic_energy)
                rows["kemax"].append(f.kinetic_energy_max)
                if writer is not None:
                    writer.append(
                        f.time,
                        f.positions,
                        contacts=np.linalg.norm(f.contact_force, axis=1) > 0,
                        plan_frame=np.array(f.plan_frame),
                        plan_time=np.array(f.plan_time),
                        tendon_tension=f.tension,
                        contact_force=f.contact_force,
                        kinetic_energy=np.array(f.kinetic_energy),
                    )
                if progress is not None:
                    progress(f)
            complete = True
        finally:
            wall = _time.perf_counter() - wall0
            if writer is not None and writer.n_frames:
                if complete:
                    writer.close()
                else:
                    writer.flush()  # keep what was computed, marked incomplete
            if rows["time"]:
                result = _certify(traj, sm, rows, opts, terrain, limits, check_trajectory, wall, complete)
                if folder is not None:
                    result["files"] = {"simulated": "simulated.npz", "physics": "physics.json"}
                    if opts.figure and complete:
                        from .figure import plot_physics

                        plot_physics(traj, rows, sm.masses, folder / "physics.png")
                        result["files"]["figure"] = "physics.png"
                    write_json_atomic(folder / "physics.json", result)
    return result


def _certify(
    traj: Trajectory,
    sm: Any,
    rows: dict[str, list[Any]],
    opts: SimulateOptions,
    terrain: Any,
    limits: Any,
    check_trajectory: Any,
    wall: float,
    complete: bool,
) -> dict[str, Any]:
    P = np.stack(rows["positions"])
    t = np.asarray(rows["time"])
    pf = np.asarray(rows["plan_frame"], dtype=np.int64)
    T_done = int(pf.max()) + 1
    plan_P = traj.positions[:T_done]
    if traj.contacts is not None:
        plan_contacts = traj.contacts[:T_done]
    else:
        plan_contacts = _heights(plan_P, terrain) <= opts.metrics.contact_tol_m
    plan_rolls = int(traj.rolled[:T_done].sum()) if traj.rolled is not None else -1
    sim_traj = Trajectory(
        positions=P,
        edges=traj.edges,
        time=t,
        min_length=traj.min_length,
        max_length=traj.max_length,
        diameter=traj.diameter,
        rate_limit=traj.rate_limit,
        min_angle=traj.min_angle,
        masses=traj.masses,
    )
    clearance = None
    for res in check_trajectory(sim_traj).results:
        if res.name == "clearance":
            clearance = None if not math.isfinite(res.worst) else float(res.worst)
    metrics = physics_metrics(
        plan_positions=plan_P,
        plan_time=traj.time[:T_done],
        plan_contacts=plan_contacts,
        plan_rolls=plan_rolls,
        sim_positions=P,
        sim_time=t,
        sim_plan_frame=pf,
        sim_heights=_heights(P, terrain),
        plan_heights_sim=None,
        tension=np.stack(rows["tension"]),
        kinetic_energy_max=np.asarray(rows["kemax"]),
        masses=sm.masses,
        edges=traj.edges,
        limits=limits,
        min_clearance_m=clearance,
        speed_factor=opts.speed_factor,
        gravity=opts.params.gravity,
        options=opts.metrics,
    )
    if plan_rolls < 0:
        metrics["rolls_planned"] = len(metrics["roll_sequence_match"]["planned"]) - 1
    metrics.update(
        complete=complete,
        frames_simulated=int(T_done),
        frames_planned=int(traj.n_frames),
        mu=opts.mu,
        stiffness_N_per_m=float(sm.model.actuator_gainprm[0, 0]),
        damping_N_s_per_m=float(-sm.model.actuator_biasprm[0, 2]),
        timestep_s=float(sm.model.opt.timestep),
        sim_time_s=float(t[-1]),
        wall_time_s=wall,
    )
    if not complete:
        metrics["verdict"] = "incomplete"
        metrics["reason"] = f"interrupted after {T_done} of {traj.n_frames} planned frames; " + metrics["reason"]
    return metrics
