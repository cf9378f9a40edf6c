"""Statics of a LAR standing on the ground: actuator forces, contact reactions, friction.

See docs/statics.md. :func:`solve_statics` solves the linear-elastic equilibrium of one
configuration with its contacts pinned; :func:`functional_gradient` gives the derivative
of its solution with respect to the positions (for the step's force constraints);
:func:`carriable` asks whether any self-stress within the force limits and the exact
friction cones carries the load (an SOCP, Clarabel).
"""

from __future__ import annotations

from .carrying import CarryResult, carriable
from .equilibrium import StaticsResult, joint_loads, solve_statics, supported_split
from .sensitivity import functional_gradient, statics_jacobians

__all__ = [
    "CarryResult",
    "StaticsResult",
    "carriable",
    "functional_gradient",
    "joint_loads",
    "solve_statics",
    "statics_jacobians",
    "supported_split",
]
