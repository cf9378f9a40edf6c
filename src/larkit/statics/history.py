"""Statics over every frame of a trajectory: the data behind ``larkit forces``.

Each frame is solved with its recorded contacts (the trajectory's ``contacts`` key, or the
vertices on the ground when it has none), pinned. Frames where the supported framework is
not infinitesimally rigid get NaN forces and count as a failure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, SolverError
from ..model import Robot
from ..runio import atomic_open
from ..trajectory import Trajectory
from .equilibrium import solve_statics

__all__ = [
    "DEFAULT_MU",
    "RUN_KEYS",
    "ForceHistory",
    "force_history",
    "force_summary",
    "ground_normals",
    "run_force_keys",
]

#: Default friction coefficient between a joint and the ground: the VTT planners' value
#: (issue 15), roughly rubber feet on concrete or hard floor.
DEFAULT_MU = 0.5


@dataclass
class ForceHistory:
    """Per-frame statics of a trajectory.

    Attributes
    ----------
    axial_force : ndarray (T, m), N, tension positive (NaN on a non-rigid frame)
    contact_force : ndarray (T, n, 3), N, zero at non-contacts
    friction_utilisation : ndarray (T,)
        ``max ||f_t|| / (mu f_n)`` over the frame's contacts.
    min_normal_force : ndarray (T,), N
    sigma_min : ndarray (T,)
        Smallest singular value of the supported rigidity matrix.
    load_ratio : ndarray (T, m)
        Each actuator's force over its limit on that side (0 where no limit).
    rigid : ndarray (T,) bool
    mu : float
    robot : Robot
    frames : int
        Frames analysed (fewer than T when interrupted).
    """

    axial_force: np.ndarray
    contact_force: np.ndarray
    friction_utilisation: np.ndarray
    min_normal_force: np.ndarray
    sigma_min: np.ndarray
    load_ratio: np.ndarray
    rigid: np.ndarray
    mu: float
    robot: Robot
    frames: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def save(self, path: str | Path) -> Path:
        """Write ``forces.npz`` atomically (the frames analysed so far)."""
        path = Path(path)
        k = self.frames
        with atomic_open(path, "wb") as fh:
            np.savez(
                fh,
                axial_force=self.axial_force[:k],
                contact_force=self.contact_force[:k],
                friction_utilisation=self.friction_utilisation[:k],
                min_normal_force=self.min_normal_force[:k],
                sigma_min=self.sigma_min[:k],
                load_ratio=self.load_ratio[:k],
                rigid=self.rigid[:k],
                **{key: self.extra[key][:k] for key in ("carry_ratio", "carriable") if key in self.extra},
                mu=np.array(self.mu),
                complete=np.array(k == self.axial_force.shape[0]),
            )
        return path


def ground_normals(positions: np.ndarray, contacts: np.ndarray, terrain: Any) -> np.ndarray | None:
    """Unit terrain normals ``(c, 3)`` at the contacts, or None on flat ground."""
    if terrain is None or not len(contacts):
        return None
    grad = np.asarray(terrain.gradient(positions[contacts, :2]), dtype=np.float64).reshape(-1, 2)
    nrm = np.concatenate([-grad, np.ones((len(contacts), 1))], axis=1)
    return nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


def force_history(
    traj: Trajectory,
    robot: Robot | None = None,
    *,
    mu: float | None = None,
    gravity: float = 9.81,
    out: str | Path | None = None,
    save_every: int = 50,
    contact_model: str = "pinned",
    carry: bool = False,
) -> ForceHistory:
    """Solve the statics of every frame of ``traj``.

    Parameters
    ----------
    traj : Trajectory
    robot : Robot, optional
        Supplies the joint masses and force parameters when the trajectory does not carry
        them (it must have the trajectory's vertices and edges); default ``traj.robot()``.
    mu : float, optional
        Friction coefficient; default the trajectory's ``mu``, else :data:`DEFAULT_MU`.
    gravity : float
        m/s^2.
    contact_model : {"pinned", "unilateral"}
        As :func:`larkit.statics.solve_statics`.
    carry : bool
        Also solve, per frame, whether some self-stress carries the load within the
        limits and the exact friction cones (:func:`larkit.statics.carriable`, an SOCP):
        ``extra["carry_ratio"] (T,)``, the smallest achievable load ratio (inf: no
        equilibrium fits the cones; NaN without force limits) and ``extra["carriable"]``.
    out : path, optional
        Write ``forces.npz`` there every ``save_every`` frames and at the end (also on an
        interrupt), so nothing computed is lost.

    Raises
    ------
    InputError
        The robot does not match the trajectory, or ``mu`` is not positive.
    """
    if robot is None:
        robot = traj.robot(0)
    elif robot.n_vertices != traj.n_vertices or not np.array_equal(robot.edges, traj.edges):
        raise InputError(
            f"--robot: {robot.name!r} has {robot.n_vertices} vertices and {robot.n_edges} actuators, "
            f"the trajectory {traj.n_vertices} and {traj.n_edges} (or other edges)"
        )
    mu = float(traj.mu if mu is None and traj.mu is not None else DEFAULT_MU if mu is None else mu)
    if not (math.isfinite(mu) and mu > 0):
        raise InputError(f"mu: must be a positive number, got {mu!r}")
    T, n, m = traj.n_frames, robot.n_vertices, robot.n_edges
    terrain = traj.terrain_model()
    if contact_model not in ("pinned", "unilateral"):
        raise InputError(f"--contact-model: expected 'pinned' or 'unilateral', got {contact_model!r}")
    hist = ForceHistory(
        np.full((T, m), np.nan),
        np.zeros((T, n, 3)),
        np.full(T, np.nan),
        np.full(T, np.nan),
        np.full(T, np.nan),
        np.full((T, m), np.nan),
        np.zeros(T, dtype=bool),
        mu,
        robot,
        extra={"contact_model": contact_model},
    )
    if carry:
        hist.extra["carry_ratio"] = np.full(T, np.nan)
        hist.extra["carriable"] = np.zeros(T, dtype=bool)
    from ..terrain import contact_vertices

    try:
        for k in range(T):
            pos = traj.positions[k]
            c = np.flatnonzero(traj.contacts[k]) if traj.contacts is not None else contact_vertices(pos, terrain)
            s = solve_statics(
                robot,
                pos,
                c,
                gravity=gravity,
                normals=ground_normals(pos, c, terrain),
                on_flexible="nan",
                contact_model=contact_model,
            )
            hist.axial_force[k] = s.axial_force
            hist.contact_force[k] = s.contact_force
            hist.sigma_min[k] = s.sigma_min
            hist.rigid[k] = s.rigid
            if s.rigid:
                hist.friction_utilisation[k] = s.friction_utilisation(mu)
                hist.min_normal_force[k] = s.min_normal_force
                hist.load_ratio[k] = s.load_ratios()
            if carry:
                from .carrying import carriable

                try:
                    cr = carriable(robot, pos, c, mu=mu, gravity=gravity, normals=ground_normals(pos, c, terrain))
                except SolverError:  # an undecided frame: NaN ratio, not counted as carriable
                    hist.extra["carry_failed"] = hist.extra.get("carry_failed", 0) + 1
                else:
                    hist.extra["carry_ratio"][k] = cr.load_ratio
                    hist.extra["carriable"][k] = cr.feasible
            hist.frames = k + 1
            if out is not None and save_every and hist.frames % save_every == 0:
                hist.save(out)
    finally:
        if out is not None and hist.frames:
            hist.save(out)
    return hist


def _nanmax(a: np.ndarray) -> float | None:
    a = a[np.isfinite(a)]
    return float(a.max()) if a.size else None


def _ratio(force: np.ndarray, limit: float | None) -> float | None:
    peak = _nanmax(force)
    return None if limit is None or peak is None else peak / limit


def force_summary(hist: ForceHistory) -> dict[str, Any]:
    """The summary keys of ``larkit forces`` (and of locomote/morph with force parameters).

    ``ok`` is False when a frame breaks a force limit, needs more friction than ``mu``,
    pulls on the ground, or is not infinitesimally rigid with its contacts; ``violation``
    then names the first such frame and actuator or contact.
    """
    k = hist.frames
    t = hist.axial_force[:k]
    lim = hist.robot.limits
    edges = hist.robot.edges
    comp = -np.where(np.isfinite(t), np.minimum(t, 0.0), np.nan)
    tens = np.where(np.isfinite(t), np.maximum(t, 0.0), np.nan)
    ratio = hist.load_ratio[:k]
    if lim.max_compression is not None or lim.max_tension is not None:
        score = ratio
    else:
        score = np.abs(t)
    finite = np.where(np.isfinite(score), score, -np.inf)
    worst_frame: int | None = None
    worst_actuator: int | None = None
    if k and np.isfinite(finite).any():
        wf, wa = np.unravel_index(int(np.argmax(finite)), finite.shape)
        worst_frame, worst_actuator = int(wf), int(wa)
    fu = hist.friction_utilisation[:k]
    fn = hist.min_normal_force[:k]
    problems: list[tuple[int, str]] = []
    for f in np.flatnonzero(~hist.rigid[:k])[:1]:
        problems.append(
            (int(f), f"frame {f}: not infinitesimally rigid with its contacts (sigma {hist.sigma_min[f]:.2g})")
        )
    bad = np.argwhere(ratio > 1.0)
    if bad.size:
        f, a = (int(v) for v in bad[0])
        side, limit = ("tension", lim.max_tension) if t[f, a] > 0 else ("compression", lim.max_compression)
        problems.append(
            (f, f"frame {f}: actuator {a} ({edges[a, 0]}-{edges[a, 1]}) {side} {abs(t[f, a]):.4g} N > {limit:g} N")
        )
    for f in np.flatnonzero(fu > 1.0)[:1]:
        problems.append((int(f), f"frame {f}: friction needed {fu[f] * hist.mu:.3g} > mu = {hist.mu:g}"))
    for f in np.flatnonzero(fn < 0.0)[:1]:
        problems.append((int(f), f"frame {f}: a contact pulls on the ground (f_n = {fn[f]:.3g} N)"))
    problems.sort()
    return {
        "max_compression_ratio": _ratio(comp, lim.max_compression),
        "max_tension_ratio": _ratio(tens, lim.max_tension),
        "max_friction_utilisation": _nanmax(fu),
        "min_normal_force_N": None if not np.isfinite(fn).any() else float(np.nanmin(fn)),
        "ok": not problems,
        "worst_frame": worst_frame,
        "worst_actuator": worst_actuator,
        "max_compression_N": _nanmax(comp),
        "max_tension_N": _nanmax(tens),
        "min_sigma": None if not np.isfinite(hist.sigma_min[:k]).any() else float(np.nanmin(hist.sigma_min[:k])),
        "mu": hist.mu,
        "frames": k,
        "non_rigid_frames": int(np.count_nonzero(~hist.rigid[:k])),
        "violation": problems[0][1] if problems else None,
        "contact_model": hist.extra.get("contact_model", "pinned"),
        **(
            {
                "carriable_every_frame": bool(np.all(hist.extra["carriable"][:k])),
                "max_carry_ratio": _nanmax(
                    np.where(np.isinf(hist.extra["carry_ratio"][:k]), np.nan, hist.extra["carry_ratio"][:k])
                ),
                "frames_not_carriable": int(np.count_nonzero(~hist.extra["carriable"][:k])),
                "frames_carry_undecided": int(hist.extra.get("carry_failed", 0)),
            }
            if "carriable" in hist.extra
            else {}
        ),
    }


#: The keys a locomote or morph summary copies from :func:`force_summary` (``ok`` as ``forces_ok``).
RUN_KEYS = (
    "max_compression_ratio",
    "max_tension_ratio",
    "max_friction_utilisation",
    "min_normal_force_N",
    "worst_frame",
    "worst_actuator",
)


def run_force_keys(traj: Trajectory, robot: Robot, mu: float, contact_model: str = "pinned") -> dict[str, Any]:
    """The force keys of a run's summary.json: :data:`RUN_KEYS`, ``forces_ok`` and the
    full :func:`force_summary` under ``forces``; computed from the recorded frames."""
    summary = force_summary(force_history(traj, robot, mu=mu, contact_model=contact_model))
    out: dict[str, Any] = {k: summary[k] for k in RUN_KEYS}
    out["forces_ok"] = summary["ok"]
    out["forces"] = summary
    return out
