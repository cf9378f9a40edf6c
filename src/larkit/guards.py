"""The sound defaults (issue 21): which guards a run has when it does not say.

``locomote``, ``morph``, ``plan`` and ``live`` run with the sound guard at
``TOL.sound_sigma`` (``min_sigma``; 0 or None turns it off, the paper's controller) and,
for a robot with force parameters (``RobotLimits.has_force_parameters``, docs/statics.md),
with the statics' force limits (``force_limits``; False turns them off). The run's
``summary.json`` says which were on (``"guards"``). Old run folders resume with the options
they were written with: a missing option there is the old default, off
(``LocomotionOptions`` and ``MorphOptions`` keep off as their own defaults, the building
blocks of the paper-faithful runs). How the floor was chosen: docs/soundness.md.
"""

from __future__ import annotations

import math
from typing import Any

from .errors import InputError
from .tolerances import TOL

__all__ = ["DEFAULT_MIN_SIGMA", "guards_summary", "resolve_force_limits", "resolve_min_sigma"]

#: The sound guard's default floor (dimensionless: R and H have unit rows).
DEFAULT_MIN_SIGMA: float = TOL.sound_sigma


def resolve_min_sigma(value: Any, where: str = "min_sigma") -> float | None:
    """The floor a run uses: ``value``, or None (off) for 0 or None.

    Raises
    ------
    InputError
        Not a finite number >= 0.
    """
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise InputError(f"{where}: must be a number >= 0 (0: the guard off), got {value!r}")
    return None if value == 0 else float(value)


def resolve_force_limits(value: Any, robot: Any) -> bool:
    """Force limits on or off: ``value``, or (None) on exactly when ``robot`` has force parameters."""
    if value is None:
        return bool(robot.limits.has_force_parameters)
    if not isinstance(value, bool):
        raise InputError(
            f"force_limits: must be true, false or None (on for a robot with force parameters), got {value!r}"
        )
    return value


def guards_summary(options: dict[str, Any]) -> dict[str, Any]:
    """``{"sigma": floor or None, "force_limits": bool}`` from a run's options (``run.json``)."""
    return {"sigma": options.get("min_sigma"), "force_limits": bool(options.get("force_limits", False))}
