r"""A solver failure is not infeasibility: confirm an "infeasible" answer by a second method.

A QP backend can report a problem infeasible when it is not (Clarabel's
``AlmostPrimalInfeasible``, DAQP's exit flag -1 on a badly conditioned working set), or
fail outright (:class:`larkit.errors.SolverError`). Before the motion step declares that
no feasible step exists, it asks :func:`confirm_infeasible` for a second opinion from a
different formulation: the elastic (phase-1) linear program

.. math::

    \min_{x,\,t}\; t \quad\text{s.t.}\quad
    |A x - b| \le t,\; G x - h \le t,\; lb - x \le t,\; x - ub \le t,\; t \ge 0,

which is always feasible, so its answer is an optimum and never an infeasibility flag.
Its optimal ``t*`` is the least violation any motion can have. The point it returns is
checked by its own residual (``QPProblem.residuals``, an upper bound on ``t*``) and its
dual objective (a lower bound, by weak duality). The infeasibility is confirmed when both
bounds exceed :attr:`larkit.tolerances.Tolerances.infeasible_violation_rtol` times the
problem's scale (the residual that ``solve_qp`` itself accepts in an optimum); when the
residual is below it, a point exists that the QP check would accept, so the first answer
was a solver failure. When the phase-1 program cannot be solved either, the answer is a
solver failure too: nothing confirmed the infeasibility.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import SolverError
from ..qp import QPProblem
from ..tolerances import TOL

__all__ = ["Confirmation", "confirm_infeasible", "least_violation"]


@dataclass(frozen=True)
class Confirmation:
    """The second opinion on an infeasible (or failed) QP.

    Attributes
    ----------
    infeasible : bool
        True when the phase-1 program confirms that no point satisfies the constraints.
    first : str
        The first answer (the backend's status or error message).
    second : str
        The phase-1 answer, in words, with its bounds.
    violation : float
        Residual of the phase-1 point: an upper bound on the least violation (units of
        the rows: m/s for rate rows, m for linearised constraints); ``nan`` when unsolved.
    lower_bound : float
        Dual objective of the phase-1 program: a lower bound on the least violation.
    threshold : float
        The violation below which the problem counts as feasible.
    """

    infeasible: bool
    first: str
    second: str
    violation: float
    lower_bound: float
    threshold: float

    def describe(self) -> str:
        """Both answers in one line."""
        return f"first answer: {self.first}; second (phase-1 LP): {self.second}"


def _scale(problem: QPProblem) -> float:
    return max(1.0, float(np.max(np.abs(problem.b), initial=0.0)), float(np.max(np.abs(problem.h), initial=0.0)))


def least_violation(problem: QPProblem) -> tuple[np.ndarray, float, float]:
    """Solve the elastic phase-1 LP of ``problem`` (module notes) with Clarabel.

    Returns
    -------
    x : ndarray (N,)
        The phase-1 point.
    violation : float
        ``max(residuals(x))``, computed here from the problem, not taken from the solver.
    lower_bound : float
        The solver's dual objective (a lower bound on the least violation, to its tolerance).

    Raises
    ------
    SolverError
        The phase-1 program could not be solved.
    """
    import clarabel

    N = problem.n
    G, h = problem.stacked_inequalities()
    A, b = problem.A, problem.b
    one = lambda k: sp.csr_matrix(np.ones((k, 1)))  # noqa: E731 (a column of ones for t)
    # Rows of [x, t] <= rhs: A x - t <= b, -A x - t <= -b, G x - t <= h, -t <= 0.
    rows = sp.vstack(
        [
            sp.hstack([A, -one(A.shape[0])]),
            sp.hstack([-A, -one(A.shape[0])]),
            sp.hstack([G, -one(G.shape[0])]),
            sp.hstack([sp.csr_matrix((1, N)), -one(1)]),
        ],
        format="csc",
    )
    rhs = np.concatenate([b, -b, h, [0.0]])
    c = np.zeros(N + 1)
    c[-1] = 1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    settings.max_iter = 400
    try:
        solver = clarabel.DefaultSolver(
            sp.csc_matrix((N + 1, N + 1)), c, rows, rhs, [clarabel.NonnegativeConeT(rows.shape[0])], settings
        )
        sol = solver.solve()
    except BaseException as exc:  # a Rust panic surfaces as a BaseException
        if isinstance(exc, KeyboardInterrupt | SystemExit):
            raise
        raise SolverError(f"phase-1 LP: clarabel failed: {exc}") from None
    status = str(sol.status)
    if status not in ("Solved", "AlmostSolved"):
        raise SolverError(f"phase-1 LP: clarabel {status} after {sol.iterations} iterations")
    x = np.asarray(sol.x)[:N]
    if not np.all(np.isfinite(x)):
        raise SolverError("phase-1 LP: non-finite point")
    eq, ineq = problem.residuals(x)
    return x, max(eq, ineq), float(sol.obj_val_dual)


def confirm_infeasible(problem: QPProblem, first: str) -> Confirmation:
    """Confirm (or refute) that ``problem`` has no feasible point, by the phase-1 LP.

    Parameters
    ----------
    problem : QPProblem
        The QP a backend called infeasible or failed on.
    first : str
        That backend's answer, kept for the report.

    Returns
    -------
    Confirmation
        ``infeasible`` True only when the least violation is certainly above the threshold.
    """
    thr = TOL.infeasible_violation_rtol * _scale(problem)
    try:
        _, viol, lower = least_violation(problem)
    except SolverError as exc:
        return Confirmation(False, first, f"unsolved ({exc})", float("nan"), float("nan"), thr)
    if viol <= thr:
        second = f"feasible: a point violates the constraints by only {viol:.3g} (<= {thr:.3g})"
        return Confirmation(False, first, second, viol, lower, thr)
    if lower > 0.5 * thr:
        second = f"infeasible: the least violation is between {lower:.3g} and {viol:.3g} (> {thr:.3g})"
        return Confirmation(True, first, second, viol, lower, thr)
    second = f"undecided: violation {viol:.3g} but its dual lower bound is only {lower:.3g}"
    return Confirmation(False, first, second, viol, lower, thr)
