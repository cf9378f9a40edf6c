"""How physically sound a recorded run is (issue 21): its sigmas and, with statics, its forces.

The per-run picture of the demo and its report, computed from the trajectory alone, so it
applies equally to guarded runs (``--min-sigma``, the sound default) and to the
paper-faithful ones (``--min-sigma 0``):

* ``sigma_h_min``: the smallest singular value of ``H = [R; C]`` over the frames, each with
  its own recorded contacts;
* ``sigma_r_min``: the smallest (3n-6)-th singular value of R, the robot's own rigidity;
* ``sigma_h_min_held``, ``sigma_r_min_held``: the same over the poses the robot stands in,
  leaving out the frames it tips from (a frame followed by a roll frame: the guard records
  those but does not keep them, docs/soundness.md);
* with :mod:`larkit.statics` (when installed in this tree): the peak actuator force (N,
  largest |axial force| over the frames, pinned contacts) and its ratio to the robot's
  weight, the friction demand ``max |f_t| / f_n`` over the contacts and frames (to
  compare with a friction coefficient mu; ``StaticsResult.friction_utilisation(1)``) and
  the frames where a pinned contact pulls.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["run_soundness"]


def run_soundness(traj_path: str | Path, *, every: int = 1) -> dict[str, Any]:
    """The soundness keys of one run's trajectory file (every ``every``-th frame and the last).

    Returns
    -------
    dict
        ``sigma_h_min``, ``sigma_r_min``, ``sigma_frame`` (the frame of the lower one);
        ``sigma_h_min_held``, ``sigma_r_min_held`` (the poses stood in, without the frames
        it tips from);
        ``peak_force_N``, ``peak_force_per_weight``, ``friction_demand`` (the largest
        ``max |f_t| / f_n`` over the frames whose contacts all push: the friction
        coefficient the run needs) and ``pulling_frames`` (frames where a pinned contact
        pulls on the ground), None without :mod:`larkit.statics`; ``frames`` analysed.
    """
    from .kinematics import rigidity_matrix
    from .locomotion.contacts import contact_rows
    from .step.sigma import frame_sigmas
    from .trajectory import load_trajectory

    traj = load_trajectory(traj_path)
    robot = traj.robot()
    T = traj.positions.shape[0]
    frames = sorted({*range(0, T, max(1, int(every))), T - 1})
    n = robot.n_vertices
    sh, sr = np.full(len(frames), np.inf), np.full(len(frames), np.inf)
    contacts = []
    for i, k in enumerate(frames):
        p = traj.positions[k]
        c = np.flatnonzero(traj.contacts[k]) if traj.contacts is not None else np.zeros(0, dtype=int)
        contacts.append(c)
        sh[i], sr[i] = frame_sigmas(p, rigidity_matrix(p, robot.edges), contact_rows(n, c))
    low = np.minimum(sh, sr)
    rolled = np.asarray(traj.rolled, dtype=bool) if traj.rolled is not None else np.zeros(T, dtype=bool)
    held = np.array([not (k + 1 < T and rolled[k + 1]) for k in frames])  # not a pose it tips from
    out: dict[str, Any] = {
        "frames": len(frames),
        "sigma_h_min": float(sh.min()),
        "sigma_r_min": float(sr.min()),
        "sigma_h_min_held": float(sh[held].min()) if held.any() else None,
        "sigma_r_min_held": float(sr[held].min()) if held.any() else None,
        "sigma_frame": int(frames[int(np.argmin(low))]),
        "peak_force_N": None,
        "peak_force_per_weight": None,
        "friction_demand": None,
        "pulling_frames": None,
    }
    try:
        from .statics import solve_statics  # type: ignore[attr-defined,unused-ignore]
    except ImportError:
        return out
    peak, demand, weight, pulling = 0.0, 0.0, None, 0
    for k, c in zip(frames, contacts, strict=True):
        if c.size == 0:
            continue
        res = solve_statics(robot, traj.positions[k], c, on_flexible="nan", sigma=False)
        weight = float(res.weight)
        if not res.rigid:
            peak = float("inf")
            continue
        peak = max(peak, float(np.nanmax(np.abs(res.axial_force))))
        fu = res.friction_utilisation(1.0)  # max |f_t| / f_n: the mu the frame needs; inf if a contact pulls
        if math.isinf(fu):
            pulling += 1
        else:
            demand = max(demand, fu)
    out.update(
        peak_force_N=peak,
        peak_force_per_weight=None if not weight else peak / weight,
        friction_demand=demand,
        pulling_frames=pulling,
    )
    return out
