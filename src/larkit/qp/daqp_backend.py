"""DAQP (dual active set, dense): the fastest general backend for small problems."""

from __future__ import annotations

import time

import numpy as np

from ..errors import SolverError
from ._problem import QPProblem, QPResult

__all__ = ["solve"]

_EXIT = {-1: "infeasible", -2: "cycling", -3: "unbounded", -4: "iteration limit", -5: "nonconvex", -6: "overdetermined"}


def solve(problem: QPProblem, *, tol: float = 1e-9, max_iter: int = 10000) -> QPResult:
    """Solve with DAQP; equalities get sense 5, bounds go first as simple bounds."""
    import daqp

    t0 = time.perf_counter()
    N, p, r = problem.n, problem.A.shape[0], problem.G.shape[0]
    big = 1e30  # DAQP's representation of an absent bound
    lb = np.where(np.isfinite(problem.lb), problem.lb, -big)
    ub = np.where(np.isfinite(problem.ub), problem.ub, big)
    rows = []
    if p:
        rows.append(problem.A.toarray())
    if r:
        rows.append(problem.G.toarray())
    A = np.vstack(rows) if rows else np.zeros((0, N))
    bupper = np.concatenate([ub, problem.b, problem.h])
    blower = np.concatenate([lb, problem.b, np.full(r, -big)])
    sense = np.zeros(N + p + r, dtype=np.int32)
    sense[N : N + p] = 5
    H = np.ascontiguousarray(problem.P.toarray())
    try:
        x, _, flag, info = daqp.solve(
            H,
            np.ascontiguousarray(problem.q),
            np.ascontiguousarray(A),
            bupper,
            blower,
            sense,
            primal_tol=tol,
            iter_limit=max_iter,
            eps_prox=-1,
        )
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt | SystemExit):
            raise
        raise SolverError(f"daqp failed: {exc}") from None
    elapsed = time.perf_counter() - t0
    iters = int(info.get("iterations", 0)) if isinstance(info, dict) else 0
    if flag in (1, 2):
        x = np.asarray(x, dtype=np.float64)
        lam = np.asarray(info["lam"]) if isinstance(info, dict) and "lam" in info else None
        z = lam[N + p :] if lam is not None and lam.size == N + p + r else None
        return QPResult("optimal", x, problem.objective(x), "daqp", iters, elapsed, z, f"exitflag {flag}")
    if flag == -1:
        return QPResult("infeasible", None, float("nan"), "daqp", iters, elapsed, None, "exitflag -1")
    raise SolverError(f"daqp: {_EXIT.get(int(flag), 'exitflag')} ({flag})")
