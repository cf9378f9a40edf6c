"""The morph loop of paper §V-B: project, descend, step through Algorithm 1 (eq. 21-23).

Each iteration at configuration ``x_k``:

1. project every target point onto the fixed outer mesh at ``x_k``: B (eq. 21);
2. energy and gradient for that B (eq. 22) and the desired velocity
   ``x_dot* = -gain grad E / (L dt)``, capped so no vertex moves more than ``max_move``;
3. one constraint-respecting step ``next_config(robot, x_k, Tracking(x_dot*), dt)``
   (eq. 23) with the ground ``z >= 0`` and clearance constraints; no vertex is held (the
   paper's morph has no contact rows; the tracking objective is strictly convex, so the
   QP is well posed without them, and the rigid-body part of the motion follows
   ``x_dot*`` as if the feet slid on the ground);
4. stop when the energy's relative decrease over ``window`` iterations falls below
   ``tol`` (after any kappa annealing), at the iteration limit, or when no feasible step
   exists.

The state of the loop is the configuration and the iteration number only, both stored with
every frame, so a run resumed from its last saved frame repeats an uninterrupted run bit
for bit (:mod:`larkit.rundir`). :func:`iterate` is the loop as a generator of frames: it
writes, draws and checks nothing.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Generator
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from ..frames import Frame, Stop
from ..model import Robot
from .energy import EnergyTerms, descent_direction, energy_from_projection, gershgorin_rows, spring_matrix
from .metrics import ShapeDistances, shape_distances
from .projection import Projection, closest_points

__all__ = ["Evaluation", "MorphOptions", "Morpher", "Stop", "iterate"]


@dataclass(frozen=True)
class MorphOptions:
    """Options of a morph (see ``docs/morphing.md``).

    Attributes
    ----------
    iterations : int
        Iteration limit.
    dt : float
        Time step of Algorithm 1 (s).
    kappa : float
        Spring weight of eq. 20 (the quadratic form, see :mod:`larkit.morphing.energy`).
    kappa_final : float or None
        Anneal kappa geometrically from ``kappa`` to this over ``anneal_iterations``
        (coarse to fine: a stiff, smooth robot first, then detail); None: constant.
    anneal_iterations : int
    gain : float
        Fraction of the safe gradient step ``1 / L`` (descent for fixed B when < 2).
    scaled : bool
        Scale each vertex's gradient by its own Gershgorin row bound instead of the
        largest one (a diagonally preconditioned descent, also safe for gain < 2;
        beyond the paper, which uses ``-grad E``): vertices with few target points move as
        fast as the others.
    max_move : float or None
        Largest vertex displacement per iteration (m); None: 2 % of the robot's bounding
        diagonal.
    tol, window : float, int
        Converged when ``E[k - window] - E[k] <= tol * E[k - window]``.
    clearance : bool
        Keep the clearance constraint (eq. 2) in the step.
    projection : str
        ``"auto"``, ``"brute"``, ``"prune"`` or ``"grid"`` (:func:`~larkit.morphing.projection.closest_points`).
    min_sigma : float or None
        The sound guard (issue 21): keep the robot's own rigidity, the (3n-6)-th singular
        value of R, at or above this at every frame (a morph holds no contacts, so H has no
        held rows). None: off (the paper); the CLI's default is ``TOL.sound_sigma``.
    force_limits : bool
        Keep every frame statically feasible on its ground contacts (force limits,
        friction cone of ``mu``, contacts that push; docs/statics.md).
    mu : float
    contact_model : str
        ``"pinned"`` or ``"unilateral"``.
    """

    iterations: int = 300
    dt: float = 0.1
    kappa: float = 0.05
    kappa_final: float | None = None
    anneal_iterations: int = 100
    gain: float = 1.0
    scaled: bool = False
    max_move: float | None = None
    tol: float = 1e-3
    window: int = 10
    clearance: bool = True
    projection: str = "auto"
    min_sigma: float | None = None
    force_limits: bool = False
    mu: float = 0.5
    contact_model: str = "pinned"

    def check(self) -> MorphOptions:
        """Raise InputError naming the option when a value is out of range."""

        def bad(name: str, what: str, value: object) -> InputError:
            return InputError(f"--{name.replace('_', '-')}: {what}, got {value!r}")

        def number(v: object) -> bool:
            return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and math.isfinite(v)

        for name in ("iterations", "window", "anneal_iterations"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < (0 if name != "window" else 1):
                raise bad(name, "must be a whole number >= " + ("1" if name == "window" else "0"), v)
        if self.iterations > 10_000_000:
            raise bad("iterations", "must be at most 10,000,000", self.iterations)
        for name in ("dt", "gain", "tol"):
            v = getattr(self, name)
            if not number(v) or v <= 0:
                raise bad(name, "must be a positive number", v)
        if self.gain >= 2:
            raise bad("gain", "must be below 2 (the gradient step would not decrease the energy)", self.gain)
        if self.dt > 10:
            raise bad("dt", "must be at most 10 s", self.dt)
        for name in ("kappa", "kappa_final"):
            v = getattr(self, name)
            if v is not None and (not number(v) or v < 0):
                raise bad(name, "must be a number >= 0", v)
        if self.max_move is not None and (not number(self.max_move) or self.max_move <= 0):
            raise bad("max_move", "must be a positive length (m)", self.max_move)
        if self.min_sigma is not None and (not number(self.min_sigma) or self.min_sigma <= 0):
            raise bad("min_sigma", "must be a positive number (0 on the command line: off)", self.min_sigma)
        if self.projection not in ("auto", "brute", "prune", "grid"):
            raise bad("projection", "must be auto, brute, prune or grid", self.projection)
        if not number(self.mu) or self.mu <= 0:
            raise bad("mu", "must be a positive number", self.mu)
        if self.contact_model not in ("pinned", "unilateral"):
            raise bad("contact_model", "must be pinned or unilateral", self.contact_model)
        return self

    def kappa_at(self, iteration: int) -> float:
        """Spring weight of an iteration (geometric annealing when ``kappa_final`` is set)."""
        if self.kappa_final is None or self.anneal_iterations == 0:
            return float(self.kappa)
        f = min(iteration / self.anneal_iterations, 1.0)
        if self.kappa == 0 or self.kappa_final == 0:
            return float(self.kappa + f * (self.kappa_final - self.kappa))
        return float(self.kappa * (self.kappa_final / self.kappa) ** f)

    def converge_from(self) -> int:
        """First iteration at which the convergence test may stop the run."""
        return (self.anneal_iterations if self.kappa_final is not None else 0) + self.window

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MorphOptions:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names}).check()


@dataclass(frozen=True)
class Evaluation:
    """What one configuration gives: projection, step bound L, energy terms, metrics."""

    projection: Projection
    L: float | np.ndarray
    terms: EnergyTerms
    kappa: float
    distances: ShapeDistances | None


class Morpher:
    """One robot morphing to one target: the per-iteration work, stateless between calls.

    Parameters
    ----------
    robot : Robot
    target : ndarray, shape (k, 3)
        Target points, already placed (m).
    faces : ndarray, shape (f, 3)
        The outer mesh of the initial configuration (robot vertex indices).
    options : MorphOptions
    metrics : bool
        Compute Chamfer and Hausdorff distances at every evaluation.
    """

    def __init__(
        self, robot: Robot, target: np.ndarray, faces: np.ndarray, options: MorphOptions, *, metrics: bool = True
    ) -> None:
        self.robot = robot
        self.target = np.ascontiguousarray(target, dtype=np.float64)
        self.q_flat = self.target.reshape(-1)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.options = options.check()
        self.metrics = metrics
        self._D = spring_matrix(robot.edges, robot.n_vertices, 1.0)
        self._tree = cKDTree(self.target) if metrics else None
        diag = float(np.linalg.norm(np.ptp(robot.positions, axis=0)))
        self.max_move = options.max_move if options.max_move is not None else 0.02 * diag

    def evaluate(self, positions: np.ndarray, iteration: int) -> Evaluation:
        """Projection (eq. 21), B, energy and gradient (eq. 22) and metrics at ``positions``."""
        kappa = self.options.kappa_at(iteration)
        proj = closest_points(self.target, positions, self.faces, method=self.options.projection)
        S = self._D * math.sqrt(kappa)
        terms, colsum = energy_from_projection(positions, self.target, self.faces, proj.face, proj.bary, proj.points, S)
        rows = gershgorin_rows(colsum, self.robot.edges, kappa)
        L: float | np.ndarray = rows if self.options.scaled else (float(rows.max()) or 1.0)
        dist = None
        if self.metrics:
            dist = shape_distances(
                self.target, positions, self.faces, target_tree=self._tree, target_sqdist=proj.sqdist
            )
        return Evaluation(projection=proj, L=L, terms=terms, kappa=kappa, distances=dist)

    def direction(self, ev: Evaluation) -> np.ndarray:
        """``x_dot*`` (3n,), m/s: the scaled, capped descent direction of eq. 22."""
        return descent_direction(
            ev.terms.gradient, ev.L, self.options.dt, gain=self.options.gain, max_move=self.max_move
        )

    def step(self, positions: np.ndarray, ev: Evaluation) -> Any:
        """One Algorithm 1 step with the tracking objective of eq. 23; returns the StepResult."""
        from ..constraints import ConstraintOptions, ForceOptions
        from ..objectives import Tracking
        from ..step import StepOptions, next_config

        o = self.options
        forces = eq = None
        if o.force_limits:  # the statics assumes feet that do not slip: hold the ground contacts
            from ..locomotion.contacts import contact_rows, contact_vertices

            forces = ForceOptions(mu=o.mu, contact_model=o.contact_model)
            held = contact_rows(self.robot.n_vertices, contact_vertices(positions))
            eq = {"A_eq": held, "b_eq": np.zeros(held.shape[0])}
        return next_config(
            self.robot,
            positions,
            Tracking(self.direction(ev)),  # type: ignore[arg-type]
            self.options.dt,
            constraints=ConstraintOptions(ground=True, clearance=self.options.clearance, forces=forces),
            **(eq or {}),
            options=StepOptions(
                min_singular_value=self.options.min_sigma, keep_singular_value=self.options.min_sigma is not None
            ),
        )

    @staticmethod
    def record(ev: Evaluation, iteration: int) -> dict[str, Any]:
        """Per-frame values stored in the trajectory (deterministic functions of the frame)."""
        d = ev.distances
        return {
            "iteration": np.int64(iteration),
            "energy": np.float64(ev.terms.total),
            "energy_dist": np.float64(ev.terms.dist),
            "energy_spring": np.float64(ev.terms.spring),
            "kappa": np.float64(ev.kappa),
            "chamfer": np.float64(d.chamfer if d else np.nan),
            "hausdorff": np.float64(d.hausdorff if d else np.nan),
        }


def _converged(energies: list[float], options: MorphOptions, iteration: int) -> bool:
    W = options.window
    if iteration < options.converge_from() or len(energies) <= W:
        return False
    old, new = energies[-1 - W], energies[-1]
    return bool(old - new <= options.tol * max(old, 1e-300))


def iterate(
    morpher: Morpher, positions: np.ndarray, time: float, iteration: int, energies: list[float]
) -> Generator[Frame, None, Stop]:
    """Iterate from a frame until the morph stops: yield each new frame, return the Stop.

    Parameters
    ----------
    morpher : Morpher
    positions : ndarray, shape (n, 3)
        The last frame's positions (m).
    time : float
        Its time (s).
    iteration : int
        Its iteration number.
    energies : list of float
        The energies of the frames so far (extended in place: the convergence test).

    Returns
    -------
    Stop
    """
    opts = morpher.options
    pos, t, it = positions, float(time), int(iteration)
    ev = morpher.evaluate(pos, it)
    while True:
        t0 = _time.perf_counter()
        if _converged(energies, opts, it):
            return Stop("converged", {"iteration": it, "time": t})
        if it >= opts.iterations:
            return Stop("iteration_limit", {"iteration": it, "time": t})
        res = morpher.step(pos, ev)
        if not res.ok:
            reason = "solver_failure" if res.status == "solver_failure" else "infeasible"
            return Stop(reason, {"iteration": it, "time": t, "why": res.reason or res.message})
        it += 1
        t = t + float(res.dt)
        pos = np.asarray(res.positions, dtype=np.float64)
        ev = morpher.evaluate(pos, it)
        energies.append(ev.terms.total)
        yield Frame(
            t, pos, length_rates=res.L_dot, records=morpher.record(ev, it), step_time_s=_time.perf_counter() - t0
        )
