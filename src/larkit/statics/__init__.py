"""Statics of a LAR standing on the ground: actuator forces, contact reactions, friction.

See docs/statics.md. :func:`solve_statics` solves the linear-elastic equilibrium of one
configuration with its contacts pinned; :func:`linearise` gives the derivative of its
solution with respect to the positions (for the step's force constraints);
:func:`carriable` asks whether any self-stress within the force limits and the exact
friction cone carries the load (an SOCP).
"""

from __future__ import annotations

from .equilibrium import StaticsResult, joint_loads, solve_statics, supported_split

__all__ = ["StaticsResult", "joint_loads", "solve_statics", "supported_split"]
