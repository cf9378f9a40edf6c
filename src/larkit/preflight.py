"""Checks a task runs before it moves a robot: a feasible start and a controllable framework."""

from __future__ import annotations

import numpy as np

from .constraints import ConstraintOptions, evaluate_constraints
from .errors import InfeasibleStartError, NotRigidError
from .model import Robot
from .rigidity import analyse
from .tolerances import TOL

__all__ = ["require_controllable", "require_feasible_start"]


def require_feasible_start(
    robot: Robot,
    positions: np.ndarray | None = None,
    options: ConstraintOptions | None = None,
    *,
    atol: float | None = None,
) -> None:
    """Raise :class:`InfeasibleStartError` naming the violated constraints (at most five shown)."""
    pos = robot.positions if positions is None else positions
    cs = evaluate_constraints(robot, pos, options or ConstraintOptions(), within=0.0)
    tol = TOL.feasibility_atol if atol is None else atol
    bad = np.flatnonzero(cs.values < -tol)
    if bad.size:
        bad = bad[np.argsort(cs.values[bad])]
        shown = "; ".join(f"{cs.describe(int(i))} = {cs.values[i]:.4g}" for i in bad[:5])
        more = f" and {bad.size - 5} more" if bad.size > 5 else ""
        raise InfeasibleStartError(f"robot {robot.name!r}: the start violates {bad.size} constraint(s): {shown}{more}")


def require_controllable(robot: Robot, positions: np.ndarray | None = None) -> None:
    """Raise :class:`NotRigidError` unless the framework is infinitesimally rigid (Prop. 2)."""
    rep = analyse(robot, positions, generic=False)
    if not rep.infinitesimally_rigid:
        raise NotRigidError(
            f"robot {robot.name!r} is not infinitesimally rigid (rank {rep.rank} < {rep.required_rank}, "
            f"{rep.n_flexes} flex(es)): its shape is not controllable by actuator lengths (Prop. 2); add actuators"
        )
