"""Every numerical tolerance larkit uses, in one place, with the reason for its value."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TOL", "Tolerances"]


@dataclass(frozen=True)
class Tolerances:
    #: Relative rank tolerance for R and H: singular values below
    #: ``rank_rtol * sigma_max * max(shape)`` count as zero. The matrices have entries of
    #: order 1 (unit direction vectors) whatever the robot's size, so the usual
    #: ``eps * max(shape)`` rule scaled up by ~1e4 separates true zeros (1e-14) from the
    #: smallest genuine singular values of lattices of 10^4 actuators (> 1e-6).
    rank_rtol: float = 1e-9
    #: A constraint value g >= -feasibility_atol (metres or radians) counts as satisfied
    #: by the checker: 1 micrometre, far below any actuator's precision, far above the
    #: round-off of a 10^4-step run.
    feasibility_atol: float = 1e-6
    #: Margin the motion step keeps from every bound (metres); a linearised constraint is
    #: asked for g + dt * grad(g) . x_dot >= step_margin, so round-off and curvature of g
    #: over one step do not push the true value below zero.
    step_margin: float = 1e-4
    #: A vertex within this height (metres) of the ground counts as in contact.
    contact_atol: float = 1e-6
    #: An "infeasible" QP answer is confirmed only when no point violates its rows by less
    #: than this, relative to ``max(1, |b|, |h|)`` (``step/infeasibility.py``): the residual
    #: ``solve_qp`` accepts in an optimum (its ``check_tol``), so a point below it is one the
    #: step would have taken, and the answer was a solver failure.
    infeasible_violation_rtol: float = 1e-6
    #: Coordinates whose magnitude exceeds this (metres) are rejected as nonsense.
    max_coordinate: float = 1e6


TOL = Tolerances()
