"""One edge of the roll graph: Algorithm 1 steps toward a target, then the roll they cause.

:func:`drive` commands the centre of mass toward a target point with the locomotion
controller's equalities (contacts held, ``M_xy x_dot = v``) and its recovery ladder, one
certified motion step (:func:`larkit.step.next_config`, obstacles among the constraints)
at a time, until the robot rolls onto a new support, reaches the goal, or cannot go on.
The roll is a rigid rotation (:mod:`larkit.locomotion.rolling`); lengths and clearances do
not change along it and the ground holds by construction of the landing angle, so only
the obstacles are certified along it (:func:`certify_roll`): every point of an actuator
moves at most ``r dtheta`` for a joint at distance ``r`` from the axis, so the obstacle
distance is Lipschitz in the angle and bisection gives a proven lower bound.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..constraints.obstacles import Obstacle, segment_values
from ..kinematics import centre_of_mass, contact_matrix
from ..locomotion.contacts import contact_vertices, height_above_ground
from ..locomotion.controller import CONTACT_LIFT, Controller, LocomotionOptions
from ..locomotion.lifting import liftable_contacts
from ..locomotion.paths import WaypointPath
from ..locomotion.recovery import RecoveryState, after_step, attempts
from ..locomotion.rolling import RollError, RollResult, roll_until_supported, rotate_about_axis
from ..model import Robot

__all__ = ["EdgeResult", "Frame", "certify_roll", "drive"]

#: Bisections of an angle interval when certifying a roll against the obstacles.
_ROLL_DEPTH = 16


@dataclass(frozen=True)
class Frame:
    """One recorded frame: reached after ``dt`` seconds by ``L_dot``, or by a roll."""

    positions: np.ndarray
    dt: float
    L_dot: np.ndarray
    rolled: bool


@dataclass
class EdgeResult:
    """What :func:`drive` did.

    Attributes
    ----------
    status : str
        ``"rolled"`` (a new support), ``"goal"`` (centre of mass within tolerance of the
        goal), ``"stalled"`` (step budget spent without a roll), ``"infeasible"`` (no
        certified step), ``"roll_blocked"`` (the roll would hit an obstacle or fail), ``"time_budget"``
        (the deadline passed).
    frames : list of Frame
    path_length : float
        Horizontal distance the centre of mass travelled (m).
    steps : int
    why : str
    """

    status: str
    frames: list[Frame] = field(default_factory=list)
    path_length: float = 0.0
    steps: int = 0
    why: str = ""

    @property
    def positions(self) -> np.ndarray | None:
        return self.frames[-1].positions if self.frames else None


def certify_roll(
    robot: Robot, before: np.ndarray, roll: RollResult, obstacles: tuple[Obstacle, ...], atol: float = 0.0
) -> tuple[bool, float]:
    """Certify the rigid rotations of ``roll`` from ``before`` against ``obstacles``.

    Returns ``(ok, value)`` (m). When ``ok``, ``value`` is a certified lower bound of the
    smallest ``d - diameter/2`` over the rolls, ``>= -atol``. When not, ``value < -atol``
    is a witness, ``d - diameter/2`` evaluated at an angle of the roll (or, if the
    bisection's depth ran out first, the lower bound); the
    bisection stops at the first such sample (a roll already known to fail need not be
    bounded further: bisecting a violated row to full depth cost ~2 s per blocked roll
    near a wall, measured in docs/planning.md).
    """
    if not obstacles or not roll.rolled:
        return True, math.inf
    e = robot.edges
    m = e.shape[0]
    pairs = np.stack(np.meshgrid(np.arange(m), np.arange(len(obstacles)), indexing="ij"), axis=-1).reshape(-1, 2)
    worst = math.inf
    pos = np.asarray(before, dtype=np.float64)
    for angle, pivot in zip(roll.angles, roll.pivots, strict=True):
        r = pos - pivot.point
        radius = np.linalg.norm(r - np.outer(r @ pivot.axis, pivot.axis), axis=1)
        lip = np.maximum(radius[e[pairs[:, 0], 0]], radius[e[pairs[:, 0], 1]]) * angle  # per unit of t in [0, 1]

        ax, pt = pivot.axis, pivot.point

        def g(rows: np.ndarray, t: np.ndarray, pos: np.ndarray = pos, ax=ax, pt=pt, angle=angle) -> np.ndarray:
            ee = e[pairs[rows, 0]]
            c, s = np.cos(t * angle)[:, None], np.sin(t * angle)[:, None]
            ends = []
            for v in (ee[:, 0], ee[:, 1]):  # Rodrigues' rotation, each row at its own angle
                r = pos[v] - pt
                ends.append(pt + r * c + np.cross(ax, r) * s + np.outer(r @ ax, ax) * (1.0 - c))
            return segment_values(ends[0], ends[1], pairs[rows, 1], obstacles, robot.limits.diameter)[0]

        k = pairs.shape[0]
        rows = np.arange(k)
        ta, tb = np.zeros(k), np.ones(k)
        ga, gb = g(rows, ta), g(rows, tb)
        bound = np.full(k, np.inf)
        for depth in range(_ROLL_DEPTH + 1):
            seen = float(min(ga.min(), gb.min()))
            if seen < -atol:
                return False, seen
            lb = 0.5 * (ga + gb - lip[rows] * (tb - ta))
            done = (lb >= 0) | (depth == _ROLL_DEPTH)
            np.minimum.at(bound, rows[done], np.minimum(lb[done], np.minimum(ga[done], gb[done])))
            keep = ~done
            if not np.any(keep):
                break
            rows, ta, tb, ga, gb = rows[keep], ta[keep], tb[keep], ga[keep], gb[keep]
            tm = 0.5 * (ta + tb)
            gm = g(rows, tm)
            rows = np.concatenate([rows, rows])
            ta, tb = np.concatenate([ta, tm]), np.concatenate([tm, tb])
            ga, gb = np.concatenate([ga, gm]), np.concatenate([gm, gb])
        worst = min(worst, float(bound.min()))
        pos = rotate_about_axis(pos, pivot.point, pivot.axis, angle)
    return worst >= -atol, worst


def drive(
    ctl: Controller,
    positions: np.ndarray,
    target: np.ndarray,
    *,
    goal: np.ndarray | None,
    goal_tolerance: float,
    max_steps: int,
    deadline: float | None = None,
    lift: bool = True,
    lift_margin: float = 2.0,
) -> EdgeResult:
    """Drive the centre of mass toward ``target`` ``(2,)`` until a roll, the goal or a stop.

    ``ctl.constraints`` (with the obstacles) is used for every step; ``ctl.terrain`` for
    contacts and rolls.

    Parameters
    ----------
    deadline : float, optional
        A ``time.perf_counter()`` instant: checked before every step, so an edge stops
        within one step's time of it (status ``"time_budget"``).
    lift : bool
        Let trailing contacts lift (:func:`larkit.locomotion.lifting.liftable_contacts`)
        while the contacts held keep the centre of mass ``lift_margin`` commanded steps
        (``lift_margin x speed x dt`` m) inside their support polygon. No effect on a
        face of three contacts.
    """
    from ..step import StepOptions, next_config

    robot = ctl.robot
    obstacles = ctl.constraints.obstacles
    pos = np.array(positions, dtype=np.float64)
    ctl.path = WaypointPath(
        "target", np.asarray(target, dtype=np.float64)[None, :], centre_of_mass(pos, robot.masses)[:2]
    )
    out = EdgeResult("stalled")
    rstate = RecoveryState()
    com0 = centre_of_mass(pos, robot.masses)[:2]
    margin = lift_margin * ctl.options.speed * ctl.options.dt
    for _ in range(max_steps):
        if deadline is not None and time.perf_counter() > deadline:
            out.status, out.why = "time_budget", "the time budget ran out during the edge"
            return out
        contacts = contact_vertices(pos, ctl.terrain)
        com_xy = centre_of_mass(pos, robot.masses)[:2]
        free = (
            liftable_contacts(pos, contacts, com_xy, np.asarray(target) - com_xy, margin)
            if lift
            else np.zeros(0, dtype=np.int64)
        )
        held = np.setdiff1d(contacts, free)
        res = None
        for attempt in attempts(rstate, ctl.options.recovery):
            v = ctl.command(pos, 0, attempt.speed_scale) if attempt.hold_com else None
            A_eq, b_eq = ctl.equalities(pos, held, v, 0.0)
            if free.size:  # released contacts: no slip while they touch, free to rise
                A_eq = sp.vstack([A_eq, contact_matrix(robot.n_vertices, free, "xy")], format="csr")
                b_eq = np.concatenate([b_eq, np.zeros(2 * free.size)])
            res = next_config(
                robot,
                pos,
                ctl.objective(attempt, pos),
                ctl.options.dt,
                A_eq=A_eq,
                b_eq=b_eq,
                constraints=ctl.constraints,
                options=StepOptions(
                    margin=attempt.margin,
                    min_singular_value=ctl.options.min_sigma,
                    keep_singular_value=ctl.options.min_sigma is not None,
                ),
            )
            if res.ok:
                break
        assert res is not None
        if not res.ok:
            out.status, out.why = "infeasible", res.reason or res.message
            return out
        rstate = after_step(rstate, attempt)
        new = res.positions.copy()
        new[held] = pos[held]
        new[free, :2] = pos[free, :2]
        out.steps += 1
        try:
            rolled = roll_until_supported(new, robot.masses, ctl.terrain)
        except RollError as exc:
            out.status, out.why = "roll_blocked", str(exc)
            return out
        # the guard keeps the poses the robot stands in; one it tips from is a pose of the roll
        if not rolled.rolled and (why := _below_floor(ctl, new, "the step")) is not None:
            out.status, out.why = "infeasible", why
            return out
        com_new = centre_of_mass(new, robot.masses)[:2]
        out.path_length += float(np.hypot(*(com_new - com0)))
        com0 = com_new
        out.frames.append(Frame(new, float(res.dt), np.asarray(res.L_dot, dtype=np.float64), False))
        if rolled.rolled:
            ok, bound = certify_roll(robot, new, rolled, obstacles)
            if not ok:
                out.frames.pop()
                out.status, out.why = "roll_blocked", f"the roll would pass {bound:.3g} m inside an obstacle's margin"
                return out
            landed = rolled.positions.copy()
            landed[:, 2] += CONTACT_LIFT - float(np.min(height_above_ground(landed, ctl.terrain)))
            if (why := _below_floor(ctl, landed, "the roll")) is not None:
                out.frames.pop()
                out.status, out.why = "infeasible", why
                return out
            out.frames.append(Frame(landed, 0.0, np.zeros(robot.n_edges), True))
            com_new = centre_of_mass(landed, robot.masses)[:2]
            out.path_length += float(np.hypot(*(com_new - com0)))
            out.status = "rolled"
            if goal is not None and float(np.hypot(*(com_new - goal))) <= goal_tolerance:
                out.status = "goal"
            return out
        if goal is not None and float(np.hypot(*(com_new - goal))) <= goal_tolerance:
            out.status = "goal"
            return out
        if float(np.hypot(*(com_new - np.asarray(target)))) <= ctl.options.waypoint_tol:
            out.why = "target reached without a roll"
            return out
        pos = new
    out.why = f"no roll within {max_steps} steps"
    return out


def _below_floor(ctl: Controller, pose: np.ndarray, what: str) -> str | None:
    """Why ``pose`` (n, 3) breaks the sound guard (sigma(H) with its own contacts, sigma(R)), or None."""
    floor = ctl.options.min_sigma
    if floor is None:
        return None
    sH, sR = ctl.frame_sigmas(pose)
    if sH >= floor and sR >= floor:
        return None
    return f"--min-sigma {floor:g}: {what} would land at sigma(H) = {sH:.3g}, sigma(R) = {sR:.3g}, below the floor"


def make_controller(robot: Robot, terrain, obstacles: tuple[Obstacle, ...], options: LocomotionOptions) -> Controller:
    """The locomotion controller with the obstacles among its step constraints."""
    ctl = Controller(robot, WaypointPath("plan", np.zeros((1, 2)), np.zeros(2)), options, terrain)
    # keep the controller's own rows (the force limits when its options ask for them)
    ctl.constraints = dataclasses.replace(ctl.constraints, obstacles=tuple(obstacles))
    return ctl
