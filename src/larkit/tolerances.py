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
    #: A constraint value below ``-step_violation`` at the motion step's trial point counts
    #: as violated, and a cut the solution misses by less needs no re-solve (metres or
    #: radians): round-off only, so a contact vertex at z = 0 moving by 1e-17 m is not a
    #: violation. Also the certifier's atol (``step.certify.certify_segment``).
    step_violation: float = 1e-12
    #: The sound guard (issue 21) asks each guarded sigma for ``floor * (1 + sigma_band)``
    #: in its linearised cut and checks ``>= floor`` at the trial point: the band absorbs
    #: the curvature of sigma over one step (and the QP's 1e-9) so a cut that is just
    #: met does not fail the exact check and cost a re-solve; 0.1 % of the floor.
    sigma_band: float = 1e-3
    #: The guard cuts every singular value below ``sigma_cluster`` times its floor, not only
    #: the smallest: where they cluster the smallest is not smooth, and a cut on one alone
    #: lets the next fall through to a re-cut at the trial point. (It did not change
    #: pyramid34's guarded formation S, which stalls at the floor either way: docs/soundness.md.)
    sigma_cluster: float = 3.0
    #: The sound default of ``--min-sigma`` (issue 21; dimensionless, unit-row R and H):
    #: below sigma(H) ~ 0.001 and sigma(R) ~ 0.0014 pyramid34's static actuator forces
    #: exceed 10 times its weight (larkit.statics, pinned contacts, over the guard-off S
    #: and seeded perturbations of it: ``benchmarks/bench_sigma_threshold.py``); 0.002 is
    #: the round value above both.
    sound_sigma: float = 0.002
    #: The guard's singular values come from the Gram matrix ``A^T A`` (``step/sigma_gram.py``),
    #: whose eigenvalues carry an absolute error ~ eps ||A||^2 (~ 1e-14 for pyramid34's unit
    #: rows): sigma to ~ 1e-14 / (2 sigma). Below ``sigma_gram_min`` that is no longer 1e-6
    #: relative, so the dense SVD takes over; 20 times below the floor, so it never decides.
    sigma_gram_min: float = 1e-4
    #: Added to Weyl's bound ``||R' - R||_2`` when it proves a trial point's sigmas above the
    #: floor without computing them: it covers the round-off of the sigmas it starts from
    #: (~1e-11 at the floor, by the Gram error above), with room.
    sigma_weyl_atol: float = 1e-9
    #: A QP row is reported active (``StepResult.active``) when its slack is within
    #: ``step_active * max(1, 1e3 margin)`` of zero: the QP tolerance is 1e-9, so 1e-7
    #: keeps rows at their bound to solver accuracy and no others.
    step_active: float = 1e-7
    #: After a roll the robot is translated up so its lowest vertex is this far (m) above
    #: the ground: the QP returns held coordinates with round-off (~1e-17 m) that would
    #: otherwise put a contact a hair below the ground and fail the step's certification.
    #: Far below ``contact_atol``: the vertex is still a contact.
    contact_lift: float = 1e-12
    #: Two times (s) this close count as the same instant (a fault at ``t`` is active at a
    #: frame time that round-off put a hair before ``t``).
    time_atol: float = 1e-12
    #: The smaller step margin (m) of recovery levels 4 and 5: when several constraints sit
    #: inside the ``step_margin`` band the margin form cannot restore them all at once; a
    #: tenth of it is still far above round-off and leaves the QP room.
    recovery_margin: float = 1e-5
    #: The own QP solver (``qp/schur.py``): a pivot of the factorised reduced Hessian below
    #: ``qp_pivot_rtol`` times the largest counts as singular, and the dual Schur system
    #: gets a ridge of ``qp_pivot_rtol * max(1, max diag)``: double precision resolves
    #: about 1e-16 relative, so 1e-14 separates rank loss from conditioning.
    qp_pivot_rtol: float = 1e-14
    #: The own QP solver: held coordinates implied by two single-entry rows must agree to
    #: this (m/s), and an optimum is accepted with multipliers ``>= -qp_dual_atol``:
    #: round-off of the active-set solves, far below the 1e-9 QP tolerance.
    qp_dual_atol: float = 1e-12
    #: A vertex within this height (metres) of the ground counts as in contact.
    contact_atol: float = 1e-6
    #: A contact whose normal force is above ``-statics_pull_rtol * weight`` (N) counts as
    #: pushing in the unilateral contact model: round-off of the elastic solve is ~1e-12 of
    #: the weight, a genuine pull that matters is a fraction of it.
    statics_pull_rtol: float = 1e-9
    #: An "infeasible" QP answer is confirmed only when no point violates its rows by less
    #: than this, relative to ``max(1, |b|, |h|)`` (``step/infeasibility.py``): the residual
    #: ``solve_qp`` accepts in an optimum (its ``check_tol``), so a point below it is one the
    #: step would have taken, and the answer was a solver failure.
    infeasible_violation_rtol: float = 1e-6
    #: Coordinates whose magnitude exceeds this (metres) are rejected as nonsense.
    max_coordinate: float = 1e6


TOL = Tolerances()
