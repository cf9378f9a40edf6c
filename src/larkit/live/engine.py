"""The one adapter between the live app and the library's tasks: one step per call.

The live loop (:mod:`larkit.live.loop`) asks the :class:`Engine` for one step of the
current mode and gets a :class:`Frame` back. Everything it knows of locomotion and
morphing goes through here:

* **drive**: :class:`larkit.locomotion.controller.Controller` with a one-waypoint path
  (the goal marker), or a goal kept one second ahead of the centre of mass along the
  velocity pad's direction; the controller's recovery ladder and rolling as in
  ``larkit locomote``;
* **morph**: :class:`larkit.morphing.morph.Morpher` (projection eq. 21, energy eq. 22,
  the tracking step eq. 23) toward a target placed by centre, scale and yaw;
* **actuator**: one Algorithm 1 step (:func:`larkit.step.next_config`) with the other contacts
  held (eq. 6) and the row ``R_k x_dot = L_dot_k`` driving actuator ``k`` toward the
  commanded length at no more than its rate limit; then rolling, as in drive.

With a scene (``larkit live ROBOT --scene SCENE``, issue 17) the robot starts where the
scene places it (:func:`larkit.planning.place_in_scene`), the scene's terrain is the
ground, and its obstacles are among the constraints of every step of every mode; a roll
is accepted only when its sweep is certified clear of them
(:func:`larkit.planning.primitives.certify_roll`), as in the planner.

When the frame generators of ``larkit.locomotion.frames`` land, only this module changes.
The engine is not thread-safe: the loop owns it and calls it from its own thread.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..guards import resolve_force_limits, resolve_min_sigma
from ..kinematics import centre_of_mass, lengths
from ..locomotion.controller import CONTACT_LIFT, COSTS, Controller, LocomotionOptions, make_objective, place_robot
from ..locomotion.paths import WaypointPath
from ..locomotion.recovery import RecoveryState
from ..model import Robot
from ..tolerances import TOL

__all__ = ["MODES", "Engine", "Frame", "Settings", "TargetSpec"]

MODES = ("drive", "morph", "actuator")
#: The velocity pad keeps the controller's goal this many seconds of travel ahead (s):
#: far enough that the last-step shortening of ``Controller.command`` never applies.
_PAD_LOOKAHEAD_S = 1.0
#: An actuator within this distance (m) of its commanded length is at it: no step is
#: taken (a step of zero rate would only add round-off).
_ACTUATOR_AT_TARGET = 1e-6


@dataclass(frozen=True)
class Settings:
    """What the UI's cost, speed and recovery controls set.

    Attributes
    ----------
    cost : str
        ``"min-rate"``, ``"sparse"`` or ``"formation"`` (drive and actuator modes).
    speed : float
        Commanded centre-of-mass speed in drive (m/s).
    dt : float
        Time step of Algorithm 1 (s of robot time per step).
    recovery : bool
        Use the recovery ladder of :mod:`larkit.locomotion.recovery` in drive.
    min_sigma : float or None
        The sound guard in every mode (docs/soundness.md): drive keeps sigma(H) and sigma(R)
        at or above it, landings included; morph keeps sigma(R); a single actuator's step
        keeps both. Default ``TOL.sound_sigma``; 0 or None: off.
    force_limits : bool or None
        The statics' force limits (docs/statics.md) in every mode, contacts held: None (the
        default) on exactly for a robot with force parameters, as ``locomote``, ``morph`` and
        ``plan`` (issue 21's sound defaults).
    """

    cost: str = "formation"
    speed: float = 0.2
    dt: float = 0.1
    recovery: bool = True
    min_sigma: float | None = TOL.sound_sigma
    force_limits: bool | None = None

    @property
    def floor(self) -> float | None:
        """The guard's floor, None when off (``min_sigma`` 0 or None)."""
        return self.min_sigma or None

    def check(self) -> Settings:
        if self.cost not in COSTS:
            raise InputError(f"cost: expected one of {', '.join(COSTS)}, got {self.cost!r}")
        for name in ("speed", "dt"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise InputError(f"{name}: must be a positive number, got {v!r}")
        if self.dt > 1.0:
            raise InputError(f"dt: must be at most 1 s for a live loop, got {self.dt!r}")
        if not isinstance(self.recovery, bool):
            raise InputError(f"recovery: must be true or false, got {self.recovery!r}")
        resolve_min_sigma(self.min_sigma)
        if self.force_limits is not None and not isinstance(self.force_limits, bool):
            raise InputError(f"force_limits: must be true, false or null, got {self.force_limits!r}")
        return self


@dataclass(frozen=True)
class TargetSpec:
    """A morph target: a built-in name or a mesh / point file, and where it stands.

    Attributes
    ----------
    name : str
        ``"cube"``, ``"l-shape"`` (``"L"`` is accepted) or a file path.
    center : tuple of float or None
        Where the target's centroid goes: ``(x, y)`` or ``(x, y, z)`` (m); None: over the
        robot where it stands now.
    scale : float
        Size relative to the robot's bounding diagonal.
    yaw_deg : float
        Rotation about the vertical axis (degrees), applied before placement.
    """

    name: str = "cube"
    center: tuple[float, ...] | None = None
    scale: float = 1.0
    yaw_deg: float = 0.0


@dataclass(frozen=True)
class Frame:
    """One step's outcome, as the loop records and shows it.

    Attributes
    ----------
    moved : bool
        Whether the robot moved (False: holding, at the goal, or no feasible step).
    positions : ndarray, shape (n, 3)
        Configuration after the step (m).
    time : float
        Robot time after the step (s).
    L_dot : ndarray, shape (m,)
        The commanded actuator rates of the step (m/s); zeros when not moved.
    contacts : ndarray, shape (n,), bool
    rolled : bool
    n_rolls : int
        Rolls in this step.
    step_time_s : float
        Wall time of the step (s).
    status : str
        ``"ok"``, ``"at goal"``, ``"holding"`` or ``"infeasible: WHY"``.
    sigma_min : float or None
        Smallest singular value of ``H`` reported by the step, if it computed one.
    energy : float or None
        Morph energy (eq. 22) after the step, in morph mode.
    """

    moved: bool
    positions: np.ndarray
    time: float
    L_dot: np.ndarray
    contacts: np.ndarray
    rolled: bool
    n_rolls: int
    step_time_s: float
    status: str
    sigma_min: float | None = None
    energy: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def _lift(positions: np.ndarray, terrain: object | None) -> np.ndarray:
    from ..locomotion.contacts import height_above_ground

    pos = positions.copy()
    pos[:, 2] += CONTACT_LIFT - float(np.min(height_above_ground(pos, terrain)))
    return pos


class Engine:
    """The robot's live state and one step of the current mode.

    Parameters
    ----------
    robot : Robot
    terrain : Terrain or None
        None: flat ground ``z = 0``.
    settings : Settings
    scene : larkit.scene.Scene or None
        Terrain, obstacles and start (its terrain replaces ``terrain``).

    Raises
    ------
    InfeasibleStartError
        The scene's start is infeasible (named).
    """

    def __init__(
        self, robot: Robot, terrain: object | None = None, settings: Settings = Settings(), scene: Any = None
    ) -> None:
        from ..morphing.outer_mesh import outer_mesh

        self.robot = robot
        self.scene = scene
        self.obstacles: tuple[Any, ...] = () if scene is None else tuple(scene.obstacles)
        self.terrain = terrain if scene is None else scene.terrain
        self.settings = settings.check()
        if scene is None:
            self.positions = place_robot(robot, terrain)
        else:
            from ..planning.planner import place_in_scene

            self.positions = place_in_scene(robot, scene)
        self.time = 0.0
        self.mode = "drive"
        self.goal = centre_of_mass(self.positions, robot.masses)[:2].copy()
        self.velocity: np.ndarray | None = None
        self.rstate = RecoveryState()
        self.faces = outer_mesh(robot.positions).faces
        self.target = TargetSpec()
        self._target_points: np.ndarray | None = None
        self._raw: dict[str, np.ndarray] = {}
        self._morpher: Any = None
        self._morph_iter = 0
        self.actuator: tuple[int, float] | None = None
        self._controller: Controller | None = None
        self._nominal = lengths(robot.positions, robot.edges)

    # ---- commands (validated here, so the API and the UI give the same one-line errors) ----
    def set_mode(self, mode: object) -> None:
        if mode not in MODES:
            raise InputError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
        self.mode = str(mode)

    def set_goal(self, x: object, y: object) -> None:
        xy = np.array([_finite(x, "x"), _finite(y, "y")])
        if np.max(np.abs(xy)) > TOL.max_coordinate:
            raise InputError(f"goal: coordinates beyond {TOL.max_coordinate:g} m")
        self.goal, self.velocity = xy, None

    def set_velocity(self, vx: object, vy: object) -> None:
        """The velocity pad: drive along ``(vx, vy)`` (m/s); zero stops."""
        v = np.array([_finite(vx, "vx"), _finite(vy, "vy")])
        if float(np.hypot(*v)) == 0.0:
            self.velocity = None
            self.goal = centre_of_mass(self.positions, self.robot.masses)[:2].copy()
        else:
            self.velocity = v

    def set_settings(self, settings: Settings) -> None:
        self.settings = settings.check()
        self._controller = None
        if self._morpher is not None:  # the morph's guard follows the settings too
            self.set_target(self.target)

    def set_target(self, spec: TargetSpec) -> None:
        """Load (once per name) and place a morph target; raises InputError naming what is wrong."""
        from ..morphing.morph import Morpher, MorphOptions
        from ..morphing.targets import load_target, place_target

        name = "l-shape" if spec.name in ("L", "l", "L-shape") else spec.name
        if not isinstance(name, str) or not name:
            raise InputError(f"target name: expected cube, L or a mesh file, got {spec.name!r}")
        scale = _finite(spec.scale, "scale")
        yaw = math.radians(_finite(spec.yaw_deg, "yaw_deg"))
        centre = None
        if spec.center is not None:
            c = spec.center
            if not isinstance(c, (list, tuple)) or len(c) not in (2, 3):
                raise InputError(f"center: expected [x, y] or [x, y, z] in metres, got {c!r}")
            centre = np.array([_finite(v, f"center[{i}]") for i, v in enumerate(c)])
        if name not in self._raw:
            self._raw[name] = load_target(name)
        raw = self._raw[name]
        cz, sz = math.cos(yaw), math.sin(yaw)
        rot = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
        mid = raw.mean(axis=0)
        q = place_target((raw - mid) @ rot.T + mid, self.positions, scale=scale, centre=centre)
        opts = MorphOptions(dt=self.settings.dt, min_sigma=self.settings.floor, force_limits=self.force_limits)
        self._morpher = Morpher(self.robot, q, self.faces, opts, metrics=False)
        self._target_points = q
        self._morph_iter = 0
        self.target = replace(spec, name=name)

    @property
    def target_points(self) -> np.ndarray | None:
        """The placed target ``(k, 3)`` (m), or None before the first target."""
        return self._target_points

    def set_actuator(self, index: object, length: object) -> None:
        m = self.robot.n_edges
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= int(index) < m:
            raise InputError(f"index: expected an actuator number 0..{m - 1}, got {index!r}")
        L = _finite(length, "length")
        lim = self.robot.limits
        if not lim.min_length <= L <= lim.max_length:
            raise InputError(f"length: {L:g} m is outside the limits [{lim.min_length:g}, {lim.max_length:g}] m")
        self.actuator = (int(index), L)

    # ---- the scene ----
    @property
    def force_limits(self) -> bool:
        """Whether the steps keep the force limits (``Settings.force_limits``, resolved for the robot)."""
        return resolve_force_limits(self.settings.force_limits, self.robot)

    def constraint_options(self) -> Any:
        """The constraints of every step: ground (the terrain), the scene's obstacles and, when
        on, the force limits (with the contacts held by the step's equalities)."""
        from ..constraints import ConstraintOptions, ForceOptions

        forces = ForceOptions() if self.force_limits else None
        return ConstraintOptions(ground=True, terrain=self.terrain, obstacles=self.obstacles, forces=forces)  # type: ignore[arg-type]

    def scene_meshes(self) -> list[dict[str, Any]]:
        """The obstacles as drawn (:func:`larkit.outputs.scene_mesh.obstacle_meshes`)."""
        from ..outputs.scene_mesh import obstacle_meshes

        return obstacle_meshes(self.obstacles, self.terrain)

    def scene_info(self) -> dict[str, Any]:
        """``GET /api/scene``: the scene's name, terrain, start, goal and each obstacle as
        drawn (kind, vertex and face counts, bounds ``lo``, ``hi`` in m); ``null``s without one."""
        terrain: Any = None if self.terrain is None else getattr(self.terrain, "to_spec", dict)()
        if self.scene is None:
            return {"name": None, "terrain": terrain, "obstacles": [], "start": None, "goal": None}
        sc = self.scene
        return {
            "name": sc.name,
            "terrain": terrain,
            "start": sc.start.tolist(),
            "goal": None if sc.goal is None else sc.goal.tolist(),
            "goal_tolerance": sc.goal_tolerance,
            "obstacles": [
                {
                    "type": m["type"],
                    "index": m["index"],
                    "vertices": len(m["vertices"]),
                    "faces": len(m["faces"]),
                    "lo": m["vertices"].min(axis=0).tolist(),
                    "hi": m["vertices"].max(axis=0).tolist(),
                }
                for m in self.scene_meshes()
            ],
        }

    def _roll_blocked(self, before: np.ndarray) -> str | None:
        """Why the roll from ``before`` (n, 3) would sweep an actuator into an obstacle's
        margin (None when it is certified clear, does not roll, or there are no obstacles)."""
        if not self.obstacles:
            return None
        from ..locomotion.rolling import RollError, roll_until_supported
        from ..planning.primitives import certify_roll

        try:
            rolled = roll_until_supported(before, self.robot.masses, self.terrain)
        except RollError:
            return None  # the step itself reports a failed roll
        if not rolled.rolled:
            return None
        hit = _sampled_roll_hit(self.robot, before, rolled, self.obstacles)
        if hit is not None:  # a pose on the way is inside a margin: blocked, no proof needed
            return f"the roll would pass {-hit:.3g} m inside an obstacle's margin"
        ok, bound = certify_roll(self.robot, before, rolled, self.obstacles)
        return None if ok else f"the roll would pass {bound:.3g} m inside an obstacle's margin"

    # ---- readouts ----
    def com(self) -> np.ndarray:
        return centre_of_mass(self.positions, self.robot.masses)

    def com_error(self) -> float:
        """Horizontal distance (m) from the centre of mass to the goal (drive)."""
        return float(np.hypot(*(self.com()[:2] - self.goal)))

    # ---- the step ----
    def step(self) -> Frame:
        """One step of the current mode from the current state; the state advances when it moved."""
        t0 = time.perf_counter()
        if self.mode == "drive":
            frame = self._drive(t0)
        elif self.mode == "morph":
            frame = self._morph(t0)
        else:
            frame = self._actuator(t0)
        if frame.moved:
            self.positions, self.time = frame.positions, frame.time
        return frame

    def _hold(self, t0: float, status: str) -> Frame:
        from ..locomotion.contacts import contact_vertices

        pos = self.positions
        return Frame(
            False,
            pos,
            self.time,
            np.zeros(self.robot.n_edges),
            _mask(len(pos), contact_vertices(pos, self.terrain)),
            False,
            0,
            time.perf_counter() - t0,
            status,
        )

    def _ctl(self) -> Controller:
        s = self.settings
        if self._controller is None:
            opts = LocomotionOptions(
                cost=s.cost,
                dt=s.dt,
                speed=s.speed,
                recovery=s.recovery,
                min_sigma=s.floor,
                force_limits=self.force_limits,
            )
            path = WaypointPath("live", self.goal[None, :].copy(), self.goal.copy())
            self._controller = Controller(self.robot, path, opts, self.terrain)
            if self.obstacles:
                self._controller.constraints = replace(self._controller.constraints, obstacles=self.obstacles)
        return self._controller

    def _drive(self, t0: float) -> Frame:
        ctl = self._ctl()
        com = self.com()[:2]
        goal, speed = self.goal, self.settings.speed
        if self.velocity is not None:
            speed = float(np.hypot(*self.velocity))
            goal = com + self.velocity * _PAD_LOOKAHEAD_S
        elif math.hypot(*(goal - com)) <= ctl.options.waypoint_tol:
            return self._hold(t0, "at goal")
        if speed != ctl.options.speed:
            ctl.options = replace(ctl.options, speed=speed)
        ctl.path = WaypointPath("live", goal[None, :].copy(), com.copy())
        rec, rstate, stop = ctl.step(self.positions, self.time, 0, self.rstate)
        if rec is None:
            why = stop.details.get("why", stop.reason) if stop else "no step"
            return self._hold(t0, f"infeasible: {why}")
        if rec.n_rolls and rec.commanded is not None and (why := self._roll_blocked(rec.commanded)) is not None:
            return self._hold(t0, f"infeasible: {why}")
        self.rstate = rstate
        return Frame(
            True,
            rec.positions,
            rec.time,
            rec.L_dot,
            _mask(self.robot.n_vertices, rec.contacts),
            rec.n_rolls > 0,
            rec.n_rolls,
            time.perf_counter() - t0,
            "ok" if rec.level == 0 else f"ok (recovery level {rec.level})",
            rec.sigma_min,
            extra=_roll_extra(rec.commanded, rec.roll_frames) if rec.n_rolls else {},
        )

    def _morph(self, t0: float) -> Frame:
        from ..locomotion.contacts import contact_vertices

        if self._morpher is None:
            self.set_target(self.target)
        m = self._morpher
        ev = m.evaluate(self.positions, self._morph_iter)
        res = m.step(self.positions, ev) if self.scene is None else self._morph_step(m, ev)
        if not res.ok:
            return self._hold(t0, f"infeasible: {res.reason or res.message}")
        self._morph_iter += 1
        pos = np.asarray(res.positions, dtype=np.float64)
        return Frame(
            True,
            pos,
            self.time + float(res.dt),
            np.asarray(res.L_dot, dtype=np.float64),
            _mask(len(pos), contact_vertices(pos, self.terrain)),
            False,
            0,
            time.perf_counter() - t0,
            "ok",
            None if res.sigma_min is None else float(res.sigma_min),
            float(ev.terms.total),
        )

    def _morph_step(self, m: Any, ev: Any) -> Any:
        """The morph step of eq. 23 (as ``Morpher.step``) on the scene's terrain and among its obstacles."""
        from dataclasses import replace as _replace

        from ..objectives import Tracking
        from ..step import StepOptions, next_config

        opts = _replace(self.constraint_options(), clearance=m.options.clearance)
        objective = Tracking(m.direction(ev))
        floor = m.options.min_sigma  # the sound guard, as Morpher.step keeps it
        guard = StepOptions(min_singular_value=floor, keep_singular_value=floor is not None)
        eq: dict[str, Any] = {}
        if opts.forces is not None:  # the statics assumes feet that do not slip: hold the contacts
            from ..locomotion.contacts import contact_rows, contact_vertices

            held = contact_rows(self.robot.n_vertices, contact_vertices(self.positions, self.terrain))
            eq = {"A_eq": held, "b_eq": np.zeros(held.shape[0])}
        return next_config(self.robot, self.positions, objective, m.options.dt, constraints=opts, options=guard, **eq)  # type: ignore[arg-type]

    def _actuator(self, t0: float) -> Frame:
        from ..locomotion.contacts import contact_rows, contact_vertices
        from ..locomotion.rolling import RollError, roll_until_supported
        from ..step import StepOptions, next_config

        if self.actuator is None:
            return self._hold(t0, "holding")
        k, target = self.actuator
        pos, n, dt = self.positions, self.robot.n_vertices, self.settings.dt
        i, j = self.robot.edges[k]
        u = pos[i] - pos[j]
        L = float(np.linalg.norm(u))
        if abs(target - L) <= _ACTUATOR_AT_TARGET:
            return self._hold(t0, "at length")
        vmax = self.robot.limits.rate_limit or math.inf
        rate = float(np.clip((target - L) / dt, -vmax, vmax))
        u /= L
        cols = np.concatenate([3 * i + np.arange(3), 3 * j + np.arange(3)])
        row = sp.csr_matrix((np.concatenate([u, -u]), (np.zeros(6, dtype=int), cols)), shape=(1, 3 * n))
        # The actuator's own feet are released (they may slide on the ground, as a morph's
        # do): with both held, an actuator lying on the ground could never change length.
        contacts = np.setdiff1d(contact_vertices(pos, self.terrain), [i, j])
        A_eq = sp.vstack([contact_rows(n, contacts), row], format="csr")
        b_eq = np.concatenate([np.zeros(3 * len(contacts)), [rate]])
        objective = make_objective(self.settings.cost, self.robot, pos, self._nominal)
        floor = self.settings.floor
        res = next_config(
            self.robot,
            pos,
            objective,
            dt,
            A_eq=A_eq,
            b_eq=b_eq,
            constraints=self.constraint_options(),
            options=StepOptions(min_singular_value=floor, keep_singular_value=floor is not None),
        )
        if not res.ok:
            return self._hold(t0, f"infeasible: {res.reason or res.message}")
        new = np.asarray(res.positions, dtype=np.float64).copy()
        new[contacts] = pos[contacts]  # held exactly, as the controller does
        try:
            rolled = roll_until_supported(new, self.robot.masses, self.terrain)
        except RollError as exc:
            return self._hold(t0, f"infeasible: {exc}")
        if rolled.rolled and (why := self._roll_blocked(new)) is not None:
            return self._hold(t0, f"infeasible: {why}")
        before = new
        new = _lift(rolled.positions, self.terrain) if rolled.rolled else new
        if floor is not None:  # the landing, with its own contacts (a roll changes them)
            sH, sR = self._ctl().frame_sigmas(new)
            if sH < floor or sR < floor:
                return self._hold(
                    t0,
                    f"infeasible: --min-sigma {floor:g}: the step would land at sigma(H) = {sH:.3g}, "
                    f"sigma(R) = {sR:.3g}, below the floor",
                )
        return Frame(
            True,
            new,
            self.time + float(res.dt),
            np.asarray(res.L_dot, dtype=np.float64),
            _mask(n, contact_vertices(new, self.terrain)),
            bool(rolled.rolled),
            int(rolled.n_rolls),
            time.perf_counter() - t0,
            "ok",
            None if res.sigma_min is None else float(res.sigma_min),
            extra=_roll_extra(before, (*rolled.frames[:-1], new)) if rolled.rolled else {},
        )


def _roll_extra(commanded: np.ndarray | None, roll_frames: tuple[np.ndarray, ...]) -> dict[str, Any]:
    """What a recording needs of a step that rolled: the commanded step's end, then each
    roll's end (the last is the frame's own positions), each its own frame (issue 14)."""
    if commanded is None:
        return {}
    return {"commanded": commanded, "roll_frames": tuple(roll_frames)}


#: Poses sampled along each rotation of a roll before it is certified (see _sampled_roll_hit).
_ROLL_SAMPLES = 17


def _sampled_roll_hit(robot: Robot, before: np.ndarray, rolled: Any, obstacles: tuple[Any, ...]) -> float | None:
    """The most negative ``d - diameter/2`` (m) at ``_ROLL_SAMPLES`` poses along each
    rotation of ``rolled``, or None when every sampled pose keeps the margins.

    A sampled violation settles that the roll is blocked at once. ``certify_roll``'s
    bisection cannot prove a truly violating interval safe, so it would split it to its
    full depth (2^16 pieces per pair: tens of seconds a roll, measured in a held live
    step); the proof is only needed, and only asked, when no sample violates.
    """
    from ..constraints.obstacles import segment_values
    from ..locomotion.rolling import rotate_about_axis

    e = robot.edges
    m, k = e.shape[0], len(obstacles)
    edge_rows, obs_rows = np.repeat(np.arange(m), k), np.tile(np.arange(k), m)
    worst = math.inf
    pos = np.asarray(before, dtype=np.float64)
    for angle, pivot in zip(rolled.angles, rolled.pivots, strict=True):
        for th in np.linspace(0.0, angle, _ROLL_SAMPLES)[1:]:
            q = rotate_about_axis(pos, pivot.point, pivot.axis, th)
            g = segment_values(q[e[edge_rows, 0]], q[e[edge_rows, 1]], obs_rows, obstacles, robot.limits.diameter)[0]
            worst = min(worst, float(np.min(g)))
        pos = rotate_about_axis(pos, pivot.point, pivot.axis, angle)
    return worst if worst < 0 else None


def _mask(n: int, contacts: np.ndarray) -> np.ndarray:
    c = np.asarray(contacts)
    if c.dtype == bool:
        return c
    mask = np.zeros(n, dtype=bool)
    mask[c] = True
    return mask


def _finite(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{name}: must be finite, got {value!r}")
    return v
