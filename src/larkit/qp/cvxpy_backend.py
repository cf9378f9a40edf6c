"""cvxpy (with Clarabel) as an independent reference in tests and benchmarks."""

from __future__ import annotations

import time

import numpy as np

from ..errors import SolverError
from ._problem import QPProblem, QPResult

__all__ = ["solve"]


def solve(problem: QPProblem, *, tol: float = 1e-9) -> QPResult:
    """Model the QP in cvxpy and solve it with Clarabel."""
    import cvxpy as cp

    t0 = time.perf_counter()
    x = cp.Variable(problem.n)
    cons = []
    if problem.A.shape[0]:
        cons.append(problem.A @ x == problem.b)
    if problem.G.shape[0]:
        cons.append(problem.G @ x <= problem.h)
    lo = np.flatnonzero(np.isfinite(problem.lb))
    hi = np.flatnonzero(np.isfinite(problem.ub))
    if lo.size:
        cons.append(x[lo] >= problem.lb[lo])
    if hi.size:
        cons.append(x[hi] <= problem.ub[hi])
    obj = cp.Minimize(0.5 * cp.quad_form(x, cp.psd_wrap(problem.P)) + problem.q @ x)
    prob = cp.Problem(obj, cons)
    try:
        prob.solve(solver=cp.CLARABEL, tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol)
    except cp.error.SolverError as exc:
        raise SolverError(f"cvxpy failed: {exc}") from None
    elapsed = time.perf_counter() - t0
    if prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        xv = np.asarray(x.value, dtype=np.float64)
        z = np.asarray(cons[-1].dual_value) if problem.G.shape[0] and not (lo.size or hi.size) else None
        return QPResult("optimal", xv, problem.objective(xv), "cvxpy", 0, elapsed, z, prob.status)
    if prob.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        return QPResult("infeasible", None, float("nan"), "cvxpy", 0, elapsed, None, prob.status)
    raise SolverError(f"cvxpy: status {prob.status}")
