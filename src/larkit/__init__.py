"""larkit: kinematics, feasibility and control of Linear Actuator Robots.

The public API (see ``docs/api.md``) is imported lazily, on first use, so that
``import larkit`` stays light: ``larkit.locomote``, ``larkit.morph``, ``larkit.resume``,
``larkit.next_config``, ``larkit.check``, ``larkit.Trajectory`` and the rest load their
modules (numpy, scipy, the solvers) only when touched.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .errors import InfeasibleStartError, InputError, LarkitError, NotRigidError, RobotFileError, SolverError
from .model import ActuatorLimits, Robot

if TYPE_CHECKING:
    from . import check, locomotion, morphing, objectives
    from .api import Run, locomote, morph, resume
    from .frames import Frame, Stop
    from .rigidity import analyse
    from .robot_io import load_robot, save_robot
    from .robots import get_robot, list_robots
    from .step import StepOptions, StepResult, next_config
    from .trajectory import Trajectory, TrajectoryError, load_trajectory, save_trajectory

__version__ = "0.1.0"

#: name -> (module, attribute; "" for the module itself), imported on first use.
_LAZY: dict[str, tuple[str, str]] = {
    "locomote": ("larkit.api", "locomote"),
    "morph": ("larkit.api", "morph"),
    "resume": ("larkit.api", "resume"),
    "Run": ("larkit.api", "Run"),
    "Frame": ("larkit.frames", "Frame"),
    "Stop": ("larkit.frames", "Stop"),
    "next_config": ("larkit.step", "next_config"),
    "StepOptions": ("larkit.step", "StepOptions"),
    "StepResult": ("larkit.step", "StepResult"),
    "Trajectory": ("larkit.trajectory", "Trajectory"),
    "TrajectoryError": ("larkit.trajectory", "TrajectoryError"),
    "load_trajectory": ("larkit.trajectory", "load_trajectory"),
    "save_trajectory": ("larkit.trajectory", "save_trajectory"),
    "analyse": ("larkit.rigidity", "analyse"),
    "get_robot": ("larkit.robots", "get_robot"),
    "list_robots": ("larkit.robots", "list_robots"),
    "load_robot": ("larkit.robot_io", "load_robot"),
    "save_robot": ("larkit.robot_io", "save_robot"),
    "check": ("larkit.check", ""),  # a callable module: larkit.check(traj) is check_trajectory(traj)
    "objectives": ("larkit.objectives", ""),
    "locomotion": ("larkit.locomotion", ""),
    "morphing": ("larkit.morphing", ""),
}

__all__ = [
    "ActuatorLimits",
    "Frame",
    "InfeasibleStartError",
    "InputError",
    "LarkitError",
    "NotRigidError",
    "Robot",
    "RobotFileError",
    "Run",
    "SolverError",
    "StepOptions",
    "StepResult",
    "Stop",
    "Trajectory",
    "TrajectoryError",
    "__version__",
    "analyse",
    "check",
    "get_robot",
    "list_robots",
    "load_robot",
    "load_trajectory",
    "locomote",
    "locomotion",
    "morph",
    "morphing",
    "next_config",
    "objectives",
    "plan",
    "resume",
    "save_robot",
    "save_trajectory",
]


def __getattr__(name: str) -> Any:
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'larkit' has no attribute {name!r}") from None
    value = importlib.import_module(module)
    if attr:
        value = getattr(value, attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


def plan(robot, scene, **kwargs):  # type: ignore[no-untyped-def]
    """Plan to a goal over terrain and around obstacles: :func:`larkit.planning.plan`.

    ``robot`` a Robot or a built-in name / robot file; ``scene`` a Scene or a built-in
    scene name / scene file; keyword arguments ``goal`` and ``options`` as there.
    Imported on first use, so ``import larkit`` stays light.
    """
    from .planning import plan as _plan
    from .robot_io import resolve_robot
    from .scene import resolve_scene

    r = resolve_robot(robot) if isinstance(robot, str) else robot
    s = resolve_scene(scene) if isinstance(scene, str) else scene
    return _plan(r, s, **kwargs)
