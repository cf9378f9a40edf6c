"""A locomotion run's inputs, from the CLI's words or from Python objects, checked before anything runs.

:func:`prepare` turns the keyword arguments of :func:`larkit.locomote` (each one a CLI
option) into a :class:`Setup`: the options, the terrain, the settled start, the path
placed relative to it and the :class:`~larkit.locomotion.controller.Controller`.
:func:`frames` is the loop as a generator, for live use and custom loops.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..errors import InputError
from ..frames import Frame, Stop
from ..guards import DEFAULT_MIN_SIGMA, resolve_force_limits, resolve_min_sigma
from ..model import Robot
from .controller import Controller, LocomotionOptions, place_robot
from .paths import BUILTIN_PATHS, WaypointPath, resolve_path
from .recovery import RecoveryState

__all__ = ["Setup", "as_robot", "frames", "parse_fault", "parse_terrain", "prepare"]

#: A path: a built-in name or a waypoint file, a WaypointPath, absolute waypoints (w, 2),
#: or a function of the start's centre of mass (3,) returning a WaypointPath.
PathSpec = str | WaypointPath | np.ndarray | Callable[[np.ndarray], WaypointPath]


def as_robot(robot: Robot | str) -> Robot:
    """A Robot as given, or the built-in robot / robot file named by ``robot``."""
    if isinstance(robot, Robot):
        return robot
    if isinstance(robot, str) or hasattr(robot, "__fspath__"):
        from ..robot_io import resolve_robot

        return resolve_robot(str(robot))
    raise InputError(f"robot: expected a Robot, a built-in robot name or a robot file, got {type(robot).__name__}")


def parse_terrain(spec: str, robot_positions: Any) -> Any:
    """``flat`` | ``slope:DEG`` | ``step:H`` to a terrain (None for flat)."""
    from ..terrain import Slope, Step

    kind, _, value = spec.partition(":")
    if kind == "flat" and not value:
        return None
    if kind in ("slope", "step") and value:
        try:
            number = float(value)
        except ValueError:
            raise InputError(f"--terrain {spec}: {value!r} is not a number") from None
        if not math.isfinite(number):
            raise InputError(f"--terrain {spec}: must be finite")
        if kind == "slope":
            if not -60.0 < number < 60.0:
                raise InputError(f"--terrain {spec}: slope angle must be in (-60, 60) degrees")
            return Slope.from_angle(math.radians(number))
        if not 0 < abs(number) <= 1.0:
            raise InputError(f"--terrain {spec}: step height must be nonzero and at most 1 m")
        return Step(height_m=number, position=float(robot_positions[:, 0].max()) + 0.25, ramp=0.05)
    raise InputError(f"--terrain {spec!r}: expected flat, slope:DEG or step:H")


def parse_fault(spec: str) -> tuple[int, float]:
    """``K@T`` (or ``K``, failing from the start) to ``(actuator, time)``."""
    k, _, t = spec.partition("@")
    try:
        actuator = int(k)
        when = float(t) if t else 0.0
    except ValueError:
        raise InputError(f"--fail-actuator {spec!r}: expected K@T (an actuator index and a time in s)") from None
    if actuator < 0 or not math.isfinite(when) or when < 0:
        raise InputError(f"--fail-actuator {spec!r}: K must be >= 0 and T a time >= 0 s")
    return actuator, when


def _path_maker(path: PathSpec) -> Callable[[np.ndarray], WaypointPath]:
    """A function of the start's centre of mass giving the path (a bad file fails here, early)."""
    if isinstance(path, WaypointPath):
        return lambda com: path
    if callable(path):
        return path
    if isinstance(path, str):
        if path not in BUILTIN_PATHS:
            resolve_path(path, np.zeros(2))
        return lambda com: resolve_path(path, com)
    w = np.asarray(path, dtype=np.float64)
    if w.ndim != 2 or w.shape[1] != 2 or len(w) == 0 or not np.all(np.isfinite(w)):
        raise InputError(f"path: waypoints must be a finite (w, 2) array of x, y (m), got shape {w.shape}")
    return lambda com: WaypointPath("waypoints", w.copy(), np.asarray(com, dtype=np.float64)[:2].copy())


@dataclass
class Setup:
    """A checked locomotion run, ready to start: nothing has run and nothing is written."""

    robot: Robot
    path: WaypointPath
    options: LocomotionOptions
    terrain: Any
    start: np.ndarray
    controller: Controller


def prepare(
    robot: Robot | str,
    *,
    path: PathSpec = "s-curve",
    cost: Any = "formation",
    dt: float = 0.1,
    speed: float = 0.2,
    max_steps: int = 3000,
    waypoint_tol: float = 0.02,
    recovery: bool = True,
    terrain: Any = "flat",
    fail_actuator: int | str | None = None,
    fail_time: float = 0.0,
    min_sigma: float | None = DEFAULT_MIN_SIGMA,
    force_limits: bool | None = None,
    mu: float = 0.5,
    contact_model: str = "pinned",
) -> Setup:
    """Check every input of a locomotion run and place the robot (see :func:`larkit.locomote`).

    ``cost`` may also be an objective of your own (an object with a ``name`` and a
    ``qp_data(robot, positions, R)`` method, :class:`larkit.objectives.Objective`): the
    run uses it where a named cost would be used (the recovery ladder still falls back
    to the formation cost). ``min_sigma`` 0 or None: the guard off; ``force_limits`` None:
    on exactly when the robot has force parameters (the sound defaults, :mod:`larkit.guards`).

    Raises
    ------
    InputError
        A bad option, path, terrain or fault; an infeasible or uncontrollable start.
    """
    from ..constraints import ConstraintOptions
    from ..kinematics import centre_of_mass
    from ..preflight import require_controllable, require_feasible_start
    from .loop import sigma_at

    robot = as_robot(robot)
    min_sigma = resolve_min_sigma(min_sigma, "--min-sigma")
    force_limits = resolve_force_limits(force_limits, robot)
    objective = None
    if not isinstance(cost, str):
        from ..objectives import Objective

        if not isinstance(cost, Objective) or not isinstance(cost.name, str):
            raise InputError(f"cost: expected a cost name or an objective (name, qp_data), got {type(cost).__name__}")
        objective, cost = cost, "formation"  # the options are checked with a named cost
    if isinstance(fail_actuator, str):
        fail_actuator, fail_time = parse_fault(fail_actuator)
    options = LocomotionOptions(
        cost=cost,
        dt=dt,
        speed=speed,
        max_steps=max_steps,
        waypoint_tol=waypoint_tol,
        recovery=bool(recovery),
        fail_actuator=fail_actuator,
        fail_time=fail_time,
        min_sigma=min_sigma,
        force_limits=bool(force_limits),
        mu=mu,
        contact_model=contact_model,
    )
    options.check(robot)
    if terrain is None or isinstance(terrain, str):
        terrain = parse_terrain(terrain or "flat", robot.positions)
    make_path = _path_maker(path)
    start = place_robot(robot, terrain)
    # Refuse a start the controller could not leave safely.
    require_controllable(robot, start)
    require_feasible_start(robot, start, ConstraintOptions(terrain=terrain))
    placed = make_path(centre_of_mass(start, robot.masses))
    ctl = Controller(robot, placed, options, terrain)
    if options.force_limits:  # the start must be statically feasible too
        require_feasible_start(robot, start, ctl.constraints)
    if objective is not None:
        options = replace(options, cost=objective.name)
        ctl.options, ctl._cost = options, objective
    if options.min_sigma is not None and (sigma0 := sigma_at(ctl, start)) < options.min_sigma:
        raise InputError(
            f"--min-sigma {options.min_sigma:g}: the start's smallest singular value of H is already "
            f"{sigma0:.4g}; give a value below it (0: the sound guard off)"
        )
    return Setup(robot, placed, options, terrain, start, ctl)


def frames(robot: Robot | str, **options: Any) -> Generator[Frame, None, Stop]:
    """The locomotion loop as a generator: the start frame, then one frame per step.

    Takes the keyword arguments of :func:`larkit.locomote` that describe the run (not
    ``out``, ``progress``, ``check`` or ``figures``); returns (``StopIteration.value``)
    the :class:`~larkit.frames.Stop`. Nothing is written, drawn or printed.

    Examples
    --------
    >>> for frame in frames("pyramid34", path="s-curve", max_steps=3):  # doctest: +SKIP
    ...     print(frame.time, frame.positions.mean(axis=0))
    """
    from .loop import LoopState, start_frame, steps

    setup = prepare(robot, **options)
    ctl, start = setup.controller, setup.start
    first = start_frame(ctl, start)
    yield first
    edges = setup.robot.edges
    diff = start[edges[:, 0]] - start[edges[:, 1]]  # as the trajectory writer computes lengths
    ctl.restore_fault(np.zeros(1), np.sqrt(np.einsum("ij,ij->i", diff, diff))[None])
    return (yield from steps(ctl, LoopState(start.copy(), 0.0, 0, 0, RecoveryState())))
