"""PIQP (proximal interior point), sparse and dense interfaces.

PITFALL (measured, issue 4): the sparse solver reads only the UPPER TRIANGLE of P. Given
the full matrix it silently runs to its iteration limit with a wildly infeasible answer,
so :func:`solve` always passes ``scipy.sparse.triu(P)``, and :func:`larkit.qp.solve_qp`
checks the residuals of every answer anyway.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from ..errors import SolverError
from ._problem import QPProblem, QPResult

__all__ = ["solve"]


def solve(problem: QPProblem, *, dense: bool = False, tol: float = 1e-9, max_iter: int = 250) -> QPResult:
    """Solve with PIQP (``dense=True`` uses its dense Cholesky interface)."""
    import piqp

    t0 = time.perf_counter()
    N = problem.n
    has_G = problem.G.shape[0] > 0
    has_A = problem.A.shape[0] > 0
    h_u = problem.h if has_G else None
    try:
        if dense:
            solver = piqp.DenseSolver()
            P = problem.P.toarray()
            A = problem.A.toarray() if has_A else None
            G = problem.G.toarray() if has_G else None
        else:
            solver = piqp.SparseSolver()
            P = sp.triu(problem.P, format="csc")  # upper triangle only: see module docstring
            A = sp.csc_matrix(problem.A) if has_A else None
            G = sp.csc_matrix(problem.G) if has_G else None
        s = solver.settings
        s.verbose = False
        s.eps_abs = tol
        s.eps_rel = tol * 1e-1
        s.max_iter = max_iter
        xl = problem.lb if np.any(np.isfinite(problem.lb)) else None
        xu = problem.ub if np.any(np.isfinite(problem.ub)) else None
        kwargs: dict = {}
        if has_A:
            kwargs.update(A=A, b=problem.b)
        if has_G:
            kwargs.update(G=G, h_u=h_u)
        if xl is not None:
            kwargs["x_l"] = xl
        if xu is not None:
            kwargs["x_u"] = xu
        solver.setup(P, problem.q, **kwargs)
        status = solver.solve()
        res = solver.result
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt | SystemExit):
            raise
        raise SolverError(f"piqp failed: {exc}") from None
    elapsed = time.perf_counter() - t0
    name = "piqp-dense" if dense else "piqp"
    iters = int(res.info.iter)
    if status == piqp.PIQP_SOLVED:
        x = np.array(res.x).reshape(N)
        z = np.array(res.z_u).reshape(-1) if has_G and hasattr(res, "z_u") else None
        return QPResult("optimal", x, problem.objective(x), name, iters, elapsed, z, str(status))
    if status == piqp.PIQP_PRIMAL_INFEASIBLE:
        return QPResult("infeasible", None, float("nan"), name, iters, elapsed, None, str(status))
    raise SolverError(f"{name}: {status} after {iters} iterations")
