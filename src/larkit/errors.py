"""Exceptions raised by larkit.

Every error a user can cause derives from :class:`LarkitError`, so the CLI can
print one line and exit with status 2 instead of a traceback.
"""

from __future__ import annotations

__all__ = [
    "InfeasibleStartError",
    "InputError",
    "LarkitError",
    "NotRigidError",
    "RobotFileError",
    "SolverError",
]


class LarkitError(Exception):
    """Base class of every error larkit raises on purpose."""


class InputError(LarkitError, ValueError):
    """An argument, option or file holds a value larkit cannot use."""


class RobotFileError(InputError):
    """A robot file is malformed; the message names the file, field and index."""


class InfeasibleStartError(LarkitError):
    """A configuration violates the robot's limits where a feasible start is required."""


class NotRigidError(LarkitError):
    """A task needs an infinitesimally rigid framework and was given a flexible one."""


class SolverError(LarkitError):
    """A QP backend failed in a way that is not a plain infeasibility."""
