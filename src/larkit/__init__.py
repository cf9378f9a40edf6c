"""larkit: kinematics, feasibility and control of Linear Actuator Robots."""

from __future__ import annotations

from .errors import InfeasibleStartError, InputError, LarkitError, NotRigidError, RobotFileError, SolverError
from .model import ActuatorLimits, Robot

__version__ = "0.1.0"

__all__ = [
    "ActuatorLimits",
    "InfeasibleStartError",
    "InputError",
    "LarkitError",
    "NotRigidError",
    "Robot",
    "RobotFileError",
    "SolverError",
    "__version__",
    "plan",
]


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
