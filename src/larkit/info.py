"""The analysis ``larkit info`` and the demo report print for a robot."""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import InfeasibleStartError
from .preflight import require_feasible_start
from .rigidity import analyse, controllability
from .robot_io import resolve_robot
from .tolerances import TOL

__all__ = ["robot_summary"]


def robot_summary(name_or_path: str) -> dict[str, Any]:
    """Rigidity, controllability on the ground and start feasibility, as plain JSON types."""
    robot = resolve_robot(name_or_path)
    report = analyse(robot)
    out: dict[str, Any] = report.to_dict()
    lim = robot.limits
    out.update(min_length=lim.min_length, max_length=lim.max_length, diameter=lim.diameter, rate_limit=lim.rate_limit)
    z = robot.positions[:, 2]
    on_ground = np.flatnonzero(z - z.min() <= TOL.contact_atol)
    if robot.n_vertices <= 2000:
        c = controllability(robot, on_ground)
        out["ground_contacts"] = {"n_vertices": int(on_ground.size), **c.__dict__}
    try:
        require_feasible_start(robot)
        out["feasible_start"], out["infeasible_reason"] = True, None
    except InfeasibleStartError as exc:
        out["feasible_start"], out["infeasible_reason"] = False, str(exc)
    return out
