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
]
