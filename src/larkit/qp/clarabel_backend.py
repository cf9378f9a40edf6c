"""Clarabel (interior point, sparse): the robust reference backend."""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from ..errors import SolverError
from ._problem import QPProblem, QPResult

__all__ = ["solve"]


def solve(problem: QPProblem, *, tol: float = 1e-9, max_iter: int = 200) -> QPResult:
    """Solve with Clarabel; ``G x <= h`` and bounds become a nonnegative cone."""
    import clarabel

    t0 = time.perf_counter()
    G, h = problem.stacked_inequalities()
    p, r = problem.A.shape[0], G.shape[0]
    Acon = sp.vstack([problem.A, G], format="csc")
    bcon = np.concatenate([problem.b, h])
    cones = []
    if p:
        cones.append(clarabel.ZeroConeT(p))
    if r:
        cones.append(clarabel.NonnegativeConeT(r))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = tol
    settings.tol_gap_rel = tol
    settings.tol_feas = tol
    settings.max_iter = max_iter
    P = sp.triu(problem.P, format="csc")
    try:
        solver = clarabel.DefaultSolver(P, problem.q, Acon, bcon, cones, settings)
        sol = solver.solve()
    except BaseException as exc:  # a Rust panic surfaces as pyo3 PanicException (a BaseException)
        if isinstance(exc, KeyboardInterrupt | SystemExit):
            raise
        raise SolverError(f"clarabel failed: {exc}") from None
    elapsed = time.perf_counter() - t0
    status = str(sol.status)
    if status in ("Solved", "AlmostSolved"):
        x = np.asarray(sol.x)
        z = np.asarray(sol.z)[p : p + problem.G.shape[0]]
        return QPResult("optimal", x, problem.objective(x), "clarabel", int(sol.iterations), elapsed, z, status)
    if status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
        return QPResult("infeasible", None, float("nan"), "clarabel", int(sol.iterations), elapsed, None, status)
    raise SolverError(f"clarabel: {status} after {sol.iterations} iterations")
