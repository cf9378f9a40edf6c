"""The QP of one motion step (DesiredMotion, eq. 13) and how it is solved, round after round.

:class:`StepQP` holds what stays fixed during a step: the objective's ``P, q``, the task
equalities, the actuator rate rows ``|R x_dot| <= v_max`` and the fast factorised solver
(:mod:`larkit.qp.schur`) when the objective allows it. Each round adds the current cuts
(:class:`larkit.step.cuts.Cuts`) and solves; the fast path is warm-started from the
previous round's working set, and whatever it cannot certify goes to the general backend.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import SolverError
from ..qp import QPProblem, solve_qp
from ..qp.schur import SchurQP
from .cuts import Cuts
from .types import StepOptions

__all__ = ["Solution", "StepQP"]


@dataclass(frozen=True)
class Solution:
    """One round's outcome.

    Attributes
    ----------
    status : str
        ``"optimal"``, ``"infeasible"`` or ``"solver failure: ..."``.
    v : ndarray (3n + extra,) or None
        The QP variable (``x_dot`` first, m/s).
    slack : ndarray or None
        ``G v - h`` of the rate rows then the cuts (``<= 0`` satisfied).
    """

    status: str
    v: np.ndarray | None
    slack: np.ndarray | None


class StepQP:
    """The step's QP: fixed data, the rate rows, the fast solver and its warm start.

    Parameters
    ----------
    data : larkit.objectives.QPData
        The objective's ``P, q`` (and extra variables, rows) at the start.
    A : scipy.sparse.csr_matrix (p, 3n)
    b : ndarray (p,)
        Task equalities ``A x_dot = b``.
    G_rate : scipy.sparse.csr_matrix (2m or 0, 3n + extra)
        ``[R; -R]``, the actuator rate rows (none without a limit).
    vmax : float or None
        The rate limit (m/s).
    options : StepOptions
    messages : list of str
        Notes for ``StepResult.message`` (appended to).
    timings : dict
        ``timings["qp"]`` accumulates the solves' seconds.
    """

    def __init__(
        self,
        data,
        A: sp.csr_matrix,
        b: np.ndarray,
        G_rate: sp.csr_matrix,
        vmax: float | None,
        options: StepOptions,
        messages: list[str],
        timings: dict,
    ) -> None:
        self.data, self.A, self.b, self.options, self.timings = data, A, b, options, timings
        self.ne = data.n_extra
        self.A_full = sp.hstack([A, sp.csr_matrix((A.shape[0], self.ne))], format="csr") if self.ne else A
        self.vmax = vmax
        self.has_rate = vmax is not None and math.isfinite(vmax)
        self.G_rate = G_rate
        self.h_rate = np.full(G_rate.shape[0], vmax if self.has_rate else 0.0)
        self.rate_keys = np.arange(G_rate.shape[0])
        self.fast = None
        if options.backend == "fast" and data.simple:
            try:
                self.fast = SchurQP(data.P, data.q, self.A_full, b, cache=options.factor_cache)
            except np.linalg.LinAlgError:
                messages.append("KKT matrix singular (dependent equalities?): general backend used")
        self.general = options.fallback_backend if options.backend == "fast" else options.backend
        self.warm: dict[int, float] | None = None  # the fast path's working set, round to round
        self.relaxed = False  # margins dropped once they cannot all be kept

    def solve(self, cuts: Cuts, x: np.ndarray, dt: float, salt: int, with_rate: bool = True) -> Solution:
        """Solve with the current cuts for a step ``dt`` (s) from ``x`` (3n,); ``salt`` keys
        this attempt's cut rows apart from an earlier attempt's in the warm start."""
        t0 = time.perf_counter()
        if cuts.count == 0 and with_rate:
            G, h, n_cut = self.G_rate, self.h_rate, 0
        else:
            Gc, hc = cuts.rows(x, dt, self.relaxed, self.ne)
            G = sp.vstack([*([self.G_rate] if with_rate else []), Gc], format="csr")
            h = np.concatenate([*([self.h_rate] if with_rate else []), hc])
            n_cut = Gc.shape[0]
        try:
            return self._solve(G, h, n_cut, salt, with_rate)
        finally:
            self.timings["qp"] += time.perf_counter() - t0

    def _solve(self, G: sp.csr_matrix, h: np.ndarray, n_cut: int, salt: int, with_rate: bool) -> Solution:
        if self.fast is not None and with_rate:
            keys = np.concatenate([self.rate_keys, 10**9 * (salt + 1) + np.arange(n_cut)]) if n_cut else self.rate_keys
            out = self.fast.solve(G, h, keys=keys, warm=self.warm, tol=self.options.tol)
            if out is not None:
                self.warm = out[2]
                return Solution("optimal", out[0], G @ out[0] - h)
        data = self.data
        if data.G_extra is not None:
            G2 = sp.vstack([data.G_extra, G], format="csr")
            h2 = np.concatenate([data.h_extra if data.h_extra is not None else np.zeros(0), h])
        else:
            G2, h2 = G, h
        try:
            res = solve_qp(QPProblem(data.P, data.q, self.A_full, self.b, G2, h2), self.general, tol=self.options.tol)
        except SolverError as exc:
            return Solution(f"solver failure: {exc}", None, None)
        if not res.ok:
            return Solution("infeasible", None, None)
        return Solution("optimal", res.x, G @ res.x - h)  # type: ignore[operator]

    def round(self, cuts: Cuts, x: np.ndarray, dt: float, salt: int, messages: list[str]) -> tuple[Solution, int]:
        """One round: solve; if the margins make it infeasible, once per step drop them
        (ask only ``g >= 0``) and solve again. Returns the solution and the solves made."""
        sol = self.solve(cuts, x, dt, salt)
        if sol.status == "infeasible" and not self.relaxed and cuts.count:
            self.relaxed = True
            messages.append("margins relaxed to 0 to find a feasible step")
            return self.solve(cuts, x, dt, salt), 2
        return sol, 1

    def why_infeasible(self, status: str, cuts: Cuts, x: np.ndarray, dt: float, salt: int) -> tuple[str, list[str]]:
        """``(reason, involved)`` for a round that found no solution: a solver failure as
        it is; otherwise whether the rate limits are the obstacle (solved without them)."""
        involved = sorted(set(cuts.labels))
        if status.startswith("solver failure"):
            return status, involved
        reason = "no motion satisfies the equalities and the linearised constraints"
        if self.has_rate and self.solve(cuts, x, dt, salt, with_rate=False).status == "optimal":
            reason = f"the actuator rate limit |L_dot| <= {self.vmax:g} m/s cannot be met with the other constraints"
            if "smallest singular value of H" in involved:  # name the floor: it is usually the cause
                reason += f" (among them the floor sigma_min(H) >= {self.options.min_singular_value:g})"
            involved.append("actuator rate limits")
        if self.A.shape[0]:
            involved.append(f"task equalities A_eq ({self.A.shape[0]} rows)")
        return reason, involved
