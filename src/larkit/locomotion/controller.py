"""The centre-of-mass controller (paper section IV-A to IV-D): the run loop.

Each step commands a horizontal centre-of-mass velocity toward the current waypoint and
asks the motion step (Algorithm 1, :func:`larkit.step.next_config`) for a feasible motion
with the chosen objective, under the task equalities

* ``C x_dot = 0``: every contact held in x, y and z (eq. 6, no slip);
* ``M_xy x_dot = v_cm``: the x, y rows of the centre-of-mass matrix (eq. 11); the height
  of the centre of mass is left free;
* ``R_k x_dot = (L_k* - L_k) / dt`` for an actuator locked by a fault at its length
  ``L_k*`` (from its failure time on): zero rate to first order, with the feedback term
  keeping the second-order drift of a linear step from accumulating.

The robot then rolls if its centre of mass left the support polygon
(:mod:`larkit.locomotion.rolling`). When no feasible step exists the run stops (the
paper's behaviour) or recovers (:mod:`larkit.locomotion.recovery`).

The loop's whole state is a function of the last recorded frame: positions, time and the
``ctl_*`` records stored with every frame. So a run resumed from its last saved frame
(:func:`resume_locomotion`) continues exactly as the uninterrupted run would have, and the
same inputs give a bit-identical trajectory. Files of a run directory are written by
:mod:`larkit.locomotion.rundir`.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..kinematics import centre_of_mass, com_matrix, lengths
from ..model import Robot, check_positions
from ..tolerances import TOL
from .contacts import contact_rows, contact_vertices, height_above_ground
from .paths import WaypointPath
from .recovery import Attempt, RecoveryState, after_step, attempts
from .rolling import RollError, roll_until_supported, settle
from .sound_recovery import ascent_velocity, ladder

__all__ = ["CONTACT_LIFT", "COSTS", "LocomotionOptions", "StepRecord", "make_objective", "place_robot"]

#: Objective names of the CLI's ``--cost``.
COSTS = ("min-rate", "sparse", "formation")

#: After a roll the lowest vertex is lifted this far (m) above the ground (``TOL.contact_lift``).
CONTACT_LIFT = TOL.contact_lift


@dataclass(frozen=True)
class LocomotionOptions:
    """Options of a locomotion run.

    Attributes
    ----------
    cost : str
        ``"min-rate"`` (eq. 14), ``"sparse"`` (L1) or ``"formation"`` (eq. 17).
    dt : float
        Time step (s).
    speed : float
        Commanded centre-of-mass speed (m/s).
    max_steps : int
        Steps after which the run stops.
    waypoint_tol : float
        A waypoint is reached when the centre of mass's ground projection is within this
        distance (m).
    recovery : bool
        Recover from infeasible steps (False: stop, as the paper does).
    fail_actuator : int or None
        An actuator that locks at its length from ``fail_time`` (s) on.
    fail_time : float
    min_sigma : float or None
        The sound guard (issue 21): keep the smallest singular value of ``H = [R; C]``
        and the robot's own rigidity (the (3n-6)-th singular value of R) at or above this
        at every frame (the motion step's ``keep_singular_value``; a step whose roll would
        land below it is rejected and the recovery ladder tries its next attempt); both are
        recorded with every frame, at the frame with its own contacts; the recovery ladder is
        the guarded one, with a rung that raises sigma(R) (:mod:`.sound_recovery`). ``None``:
        off (the paper). The CLI's default is ``DEFAULT_MIN_SIGMA``.
    force_limits : bool
        Keep every frame statically feasible (:mod:`larkit.constraints.forces`): the
        robot's force limits, the friction cone of ``mu``, contacts that push; a roll
        that would land on an infeasible pose is refused like an infeasible step.
    mu : float
        Friction coefficient between the joints and the ground (docs/statics.md).
    contact_model : str
        ``"pinned"`` or ``"unilateral"`` (:func:`larkit.statics.solve_statics`).
    """

    cost: str = "formation"
    dt: float = 0.1
    speed: float = 0.2
    max_steps: int = 3000
    waypoint_tol: float = 0.02
    recovery: bool = True
    fail_actuator: int | None = None
    fail_time: float = 0.0
    min_sigma: float | None = None
    force_limits: bool = False
    mu: float = 0.5
    contact_model: str = "pinned"

    def check(self, robot: Robot) -> None:
        """Raise InputError naming the first bad option."""
        if self.cost not in COSTS:
            raise InputError(f"--cost: expected one of {', '.join(COSTS)}, got {self.cost!r}")
        for name in ("dt", "speed", "waypoint_tol"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"--{name.replace('_', '-')}: must be a positive number, got {value!r}")
        if not (isinstance(self.max_steps, int) and self.max_steps >= 1):
            raise InputError(f"--max-steps: must be a positive integer, got {self.max_steps!r}")
        if self.min_sigma is not None and not (
            _is_number(self.min_sigma) and math.isfinite(self.min_sigma) and self.min_sigma > 0
        ):
            raise InputError(
                f"--min-sigma: must be a positive number (0 on the command line: off), got {self.min_sigma!r}"
            )
        if not (isinstance(self.mu, (int, float)) and math.isfinite(self.mu) and self.mu > 0):
            raise InputError(f"--mu: must be a positive number, got {self.mu!r}")
        if self.contact_model not in ("pinned", "unilateral"):
            raise InputError(f"--contact-model: expected pinned or unilateral, got {self.contact_model!r}")
        if self.fail_actuator is not None:
            # a run folder's options are read back as they were written: a damaged value
            # must be named here, not fail later as an index
            if not (isinstance(self.fail_actuator, int) and not isinstance(self.fail_actuator, bool)):
                raise InputError(f"--fail-actuator: must be an actuator index, got {self.fail_actuator!r}")
            if not _is_number(self.fail_time):
                raise InputError(f"--fail-actuator: the failure time must be seconds, got {self.fail_time!r}")
            if not 0 <= self.fail_actuator < robot.n_edges:
                raise InputError(
                    f"--fail-actuator: actuator {self.fail_actuator} does not exist "
                    f"(robot {robot.name!r} has {robot.n_edges}, 0..{robot.n_edges - 1})"
                )
            if not (math.isfinite(self.fail_time) and self.fail_time >= 0):
                raise InputError(f"--fail-actuator: the failure time must be >= 0 s, got {self.fail_time}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def make_objective(name: str, robot: Robot, positions: np.ndarray, nominal: np.ndarray) -> Any:
    """The objective of a step: ``"min-rate"``, ``"sparse"``, ``"formation"`` (mean nominal
    length) or ``"nominal"`` (Tracking of eq. 15's velocity toward each actuator's own
    nominal length ``nominal`` ``(m,)``)."""
    from ..objectives import Formation, MinRate, SparseRate, Tracking, formation_velocity

    if name == "min-rate":
        return MinRate()
    if name == "sparse":
        return SparseRate()
    if name == "formation":
        return Formation(float(np.mean(nominal)))
    if name == "nominal":
        return Tracking(formation_velocity(positions, robot.edges, nominal))
    raise InputError(f"unknown objective {name!r}")


def _lift(positions: np.ndarray, terrain: object | None) -> np.ndarray:
    pos = positions.copy()
    pos[:, 2] += CONTACT_LIFT - float(np.min(height_above_ground(pos, terrain)))
    return pos


def place_robot(robot: Robot, terrain: object | None) -> np.ndarray:
    """The start: the robot's nominal configuration put down on the terrain and settled.

    Raises
    ------
    RollError
        The robot cannot come to rest (it would roll more than the roll limit).
    """
    return _lift(settle(robot.positions, robot.masses, terrain).positions, terrain)


@dataclass(frozen=True)
class StepRecord:
    """What one iteration of the loop produced (for the caller's bookkeeping)."""

    positions: np.ndarray
    time: float
    L_dot: np.ndarray
    contacts: np.ndarray
    n_rolls: int
    level: int
    min_clearance: float
    step_time_s: float
    sigma_min: float | None = None
    #: When the step ended with the CoM outside the support polygon: the commanded step's
    #: end (``positions`` is then the configuration after the last roll) and the
    #: configuration after each roll. A trajectory records each as its own frame.
    commanded: np.ndarray | None = None
    roll_frames: tuple[np.ndarray, ...] = ()
    sigma_rigidity: float | None = None


@dataclass(frozen=True)
class Stop:
    """Why a run stopped, with details (for ``summary.json``)."""

    reason: str
    details: dict[str, Any]


class Controller:
    """The loop's fixed data and one step of it.

    Parameters
    ----------
    robot : Robot
    path : WaypointPath
    options : LocomotionOptions
    terrain : Terrain or None
    """

    def __init__(self, robot: Robot, path: WaypointPath, options: LocomotionOptions, terrain: object | None) -> None:
        from ..constraints import ConstraintOptions

        options.check(robot)
        self.robot, self.path, self.options, self.terrain = robot, path, options, terrain
        self.nominal = lengths(robot.positions, robot.edges)
        self.M_xy = com_matrix(robot.masses)[:2]
        self.constraints = ConstraintOptions(ground=True, terrain=terrain)  # type: ignore[arg-type]
        if options.force_limits:
            from ..constraints import ForceOptions

            forces = ForceOptions(mu=options.mu, contact_model=options.contact_model)
            self.constraints = ConstraintOptions(ground=True, terrain=terrain, forces=forces)  # type: ignore[arg-type]
        self._cost = make_objective(options.cost, robot, robot.positions, self.nominal)
        self._formation = make_objective("formation", robot, robot.positions, self.nominal)
        #: Length (m) of the failed actuator, fixed at the first frame at or after its failure.
        self.locked_length: float | None = None
        #: The recovery ladder: with the guard on, the one with the sigma ascent (sound_recovery).
        self.levels, self.holds = ladder(options.min_sigma is not None)

    def failed(self, t: float) -> bool:
        """Whether the fault (if any) is active at time ``t`` (s)."""
        return self.options.fail_actuator is not None and t >= self.options.fail_time - TOL.time_atol

    def restore_fault(self, time: np.ndarray, lengths: np.ndarray) -> None:
        """Set the locked length from a recorded run (``time (T,)``, ``lengths (T, m)``) when resuming."""
        k = self.options.fail_actuator
        if k is None:
            return
        hit = np.flatnonzero(time >= self.options.fail_time - TOL.time_atol)
        if hit.size:
            self.locked_length = float(lengths[hit[0], k])

    def objective(self, attempt: Attempt, positions: np.ndarray) -> Any:
        if attempt.objective == "cost":
            return self._cost
        if attempt.objective == "formation":
            return self._formation
        return make_objective("nominal", self.robot, positions, self.nominal)

    def next_waypoint(self, positions: np.ndarray, index: int) -> int:
        """Skip every waypoint already reached (the centre of mass within the tolerance)."""
        com = centre_of_mass(positions, self.robot.masses)[:2]
        w = self.path.waypoints
        while index < len(w) and math.hypot(*(w[index] - com)) <= self.options.waypoint_tol:
            index += 1
        return index

    def command(self, positions: np.ndarray, index: int, scale: float) -> np.ndarray:
        """Horizontal centre-of-mass velocity ``(2,)`` toward waypoint ``index`` (m/s),
        shortened on the last step so the centre of mass lands on the waypoint."""
        com = centre_of_mass(positions, self.robot.masses)[:2]
        d = self.path.waypoints[index] - com
        dist = math.hypot(*d)
        if dist == 0.0 or scale == 0.0:
            return np.zeros(2)
        speed = min(self.options.speed * scale, dist / self.options.dt)
        return d * (speed / dist)

    def equalities(
        self, positions: np.ndarray, contacts: np.ndarray, v_cm: np.ndarray | None, t: float
    ) -> tuple[sp.csr_matrix, np.ndarray]:
        """``A_eq, b_eq``: contacts held, the CoM's x, y velocity (unless ``None``), a locked actuator."""
        n = self.robot.n_vertices
        blocks: list[sp.spmatrix] = [contact_rows(n, contacts)]
        rhs = [np.zeros(3 * len(contacts))]
        if v_cm is not None:
            blocks.append(self.M_xy)
            rhs.append(np.asarray(v_cm, dtype=np.float64))
        k = self.options.fail_actuator
        if k is not None and self.failed(t):
            i, j = self.robot.edges[k]
            u = positions[i] - positions[j]
            L = float(np.linalg.norm(u))
            if self.locked_length is None:
                self.locked_length = L  # the first frame at or after the failure time
            u = u / L
            cols = np.concatenate([3 * i + np.arange(3), 3 * j + np.arange(3)])
            blocks.append(sp.csr_matrix((np.concatenate([u, -u]), (np.zeros(6, dtype=int), cols)), shape=(1, 3 * n)))
            rhs.append(np.array([(self.locked_length - L) / self.options.dt]))
        return sp.vstack(blocks, format="csr"), np.concatenate(rhs)

    def roll_refused(self, stepped: np.ndarray, positions: np.ndarray, contacts: np.ndarray) -> str | None:
        """With ``force_limits``: why the pose after the roll this step triggers is not
        statically feasible (None when it is, or when the step does not roll)."""
        if not self.options.force_limits:
            return None
        new = stepped.copy()
        new[contacts] = positions[contacts]
        try:
            rolled = roll_until_supported(new, self.robot.masses, self.terrain)
        except RollError:
            return None  # the caller reports the roll failure itself
        if not rolled.rolled:
            return None
        from ..constraints import ConstraintKind, evaluate_constraints

        landed = _lift(rolled.positions, self.terrain)
        assert self.constraints.forces is not None
        forces = replace(self.constraints.forces, contacts=None)
        cs = evaluate_constraints(
            self.robot, landed, replace(self.constraints, forces=forces, clearance=False), within=0.0
        )
        bad = cs.of_kind(ConstraintKind.FORCE)
        bad = bad[cs.values[bad] < 0]
        if not bad.size:
            return None
        return "the pose after the roll is not statically feasible: " + cs.describe(int(bad[np.argmin(cs.values[bad])]))

    def step(
        self, positions: np.ndarray, t: float, waypoint: int, rstate: RecoveryState
    ) -> tuple[StepRecord | None, RecoveryState, Stop | None]:
        """One iteration: try the recovery ladder's attempts, take the first feasible step, roll.

        Returns the new frame (``None`` when the run must stop), the recovery state after
        it, and why the run stops (``None`` to go on).
        """
        from ..step import StepOptions, next_config

        t0 = time.perf_counter()
        contacts = contact_vertices(positions, self.terrain)
        failures: list[dict[str, Any]] = []
        for attempt in attempts(rstate, self.options.recovery, self.levels):
            v = self.command(positions, waypoint, attempt.speed_scale) if attempt.hold_com else None
            A_eq, b_eq = self.equalities(positions, contacts, v, t)
            if attempt.objective == "sigma":  # the guarded ladder's ascent (sound_recovery)
                assert self.options.min_sigma is not None
                from ..objectives import Tracking

                vel = ascent_velocity(self.robot, positions, A_eq, self.options.speed, self.options.min_sigma)
                objective: Any = Tracking(vel)
            else:
                objective = self.objective(attempt, positions)
            res = next_config(
                self.robot,
                positions,
                objective,
                self.options.dt,
                A_eq=A_eq,
                b_eq=b_eq,
                constraints=self.constraints,
                options=StepOptions(
                    margin=attempt.margin,
                    min_singular_value=self.options.min_sigma,
                    keep_singular_value=self.options.min_sigma is not None,
                ),
            )
            why = self.roll_refused(res.positions, positions, contacts) if res.ok else None
            if res.ok and why is None:
                landed = self._land(positions, res.positions, contacts, t)
                if not isinstance(landed, str):
                    break
                why = landed  # the sound guard rejects a landing below the floor
            if res.status == "solver_failure":  # not infeasibility: no recovery level can help
                com = centre_of_mass(positions, self.robot.masses)
                where = {"time": t, "com": com.tolist(), "waypoint": waypoint, "why": res.reason}
                return None, rstate, Stop("solver_failure", {**where, "level": attempt.level})
            if why is not None:
                res = replace(res, status="infeasible", reason=why)
            failures.append(
                {
                    "level": attempt.level,
                    "objective": attempt.objective,
                    "reason": res.reason or res.message,
                    "constraints": list(res.involved or res.active),
                }
            )
        else:
            com = centre_of_mass(positions, self.robot.masses)
            first = failures[0]
            return (
                None,
                rstate,
                Stop(
                    "infeasible",
                    {
                        "time": t,
                        "com": com.tolist(),
                        "waypoint": waypoint,
                        "why": first["reason"],
                        "constraints": first["constraints"],
                        "attempts": failures,
                    },
                ),
            )
        if isinstance(landed, Stop):
            return None, rstate, landed
        new, rolled, sig_frame, commanded = landed
        # each roll a frame of its own; the lift (a vertical translation by round-off) goes with the last
        roll_frames = (*rolled.frames[:-1], new) if rolled.rolled else ()
        record = StepRecord(
            positions=new,
            time=t + float(res.dt),
            L_dot=np.asarray(res.L_dot, dtype=np.float64),
            contacts=contact_vertices(new, self.terrain),
            n_rolls=rolled.n_rolls,
            level=attempt.level,
            min_clearance=clear if math.isfinite(clear := float(res.min_clearance)) else clearance_at(self.robot, new),
            step_time_s=time.perf_counter() - t0,
            sigma_min=None if sig_frame is None else sig_frame[0],
            sigma_rigidity=None if sig_frame is None else sig_frame[1],
            commanded=commanded if rolled.rolled else None,
            roll_frames=roll_frames,
        )
        return record, after_step(rstate, attempt, self.holds), None

    def frame_sigmas(self, positions: np.ndarray) -> tuple[float, float]:
        """``(sigma_min(H), sigma_R)`` at a frame, ``H = [R; C]`` with the frame's own contacts."""
        from ..step.sigma import frame_sigmas
        from ..step.structure import static_for

        held = contact_rows(self.robot.n_vertices, contact_vertices(positions, self.terrain))
        R = static_for(self.robot.edges, self.robot.n_vertices).rigidity(positions)  # = rigidity_matrix, cheaper
        # the guard's cluster cap: the next step's start at this frame finds its cuts cached
        cap = TOL.sigma_cluster * self.options.min_sigma if self.options.min_sigma is not None else 0.0
        return frame_sigmas(positions, R, held, self.robot.edges, cap)

    def _land(
        self, start: np.ndarray, stepped: np.ndarray, contacts: np.ndarray, t: float
    ) -> tuple[np.ndarray, Any, tuple[float, float] | None, np.ndarray] | Stop | str:
        """The frame a feasible step lands on: the held contacts exact, rolled until supported;
        with the sigmas there (None with the guard off) and the commanded step's end before any roll.

        With the guard on, a landing whose sigma(H) (with its new contacts) or sigma(R) is
        below ``min_sigma`` is rejected (a reason string): a roll changes the contact rows,
        and so sigma(H), in one jump that no cut of the step can see (issue 21).
        """
        new = stepped.copy()
        new[contacts] = start[contacts]  # held exactly: drop the QP's round-off on held coordinates
        try:
            rolled = roll_until_supported(new, self.robot.masses, self.terrain)
        except RollError as exc:
            com = centre_of_mass(new, self.robot.masses)
            return Stop("roll_failed", {"time": t, "com": com.tolist(), "why": str(exc)})
        commanded = new
        new = _lift(rolled.positions, self.terrain) if rolled.rolled else new
        if self.options.min_sigma is None:
            return new, rolled, None, commanded
        sH, sR = self.frame_sigmas(new)
        floor = self.options.min_sigma
        if sH < floor or sR < floor:
            what = "a roll" if rolled.rolled else "the step"
            return (
                f"--min-sigma {floor:g}: {what} would land at sigma(H) = {sH:.3g}, sigma(R) = {sR:.3g}, below the floor"
            )
        return new, rolled, (sH, sR), commanded

    def pending_roll(self, positions: np.ndarray) -> tuple[np.ndarray, ...]:
        """The roll frames still owed after ``positions`` (empty when it is supported).

        A run interrupted between a commanded step's frame and its roll frames resumes
        by recording these first, so it ends as an uninterrupted run does.
        """
        rolled = roll_until_supported(positions, self.robot.masses, self.terrain)
        if not rolled.rolled:
            return ()
        return (*rolled.frames[:-1], _lift(rolled.positions, self.terrain))


def contact_mask(n: int, contacts: np.ndarray) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    mask[contacts] = True
    return mask


def clearance_at(robot: Robot, positions: np.ndarray) -> float:
    """Smallest distance (m) between actuators sharing no joint (``inf`` if there is no such pair)."""
    from ..constraints.clearance import min_clearance

    return min_clearance(check_positions(positions), robot.edges, robot.limits.diameter)
