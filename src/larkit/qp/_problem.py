"""The QP data types shared by every backend: :class:`QPProblem` and :class:`QPResult`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypeAlias

import numpy as np
import scipy.sparse as sp

from ..errors import InputError

__all__ = ["QPProblem", "QPResult"]

Matrix: TypeAlias = sp.spmatrix | sp.sparray | np.ndarray


def _as_csr(M: Matrix | None, cols: int, name: str) -> sp.csr_matrix:
    if M is None:
        return sp.csr_matrix((0, cols))
    out = sp.csr_matrix(M, dtype=np.float64)
    if out.shape[1] != cols:
        raise InputError(f"QPProblem.{name}: expected {cols} columns, got shape {out.shape}")
    return out


def _as_vec(v: np.ndarray | None, size: int, name: str, fill: float = 0.0, finite: bool = True) -> np.ndarray:
    if v is None:
        return np.full(size, fill)
    out = np.asarray(v, dtype=np.float64).reshape(-1)
    if out.shape != (size,):
        raise InputError(f"QPProblem.{name}: expected {size} values, got shape {np.shape(v)}")
    if finite and not np.all(np.isfinite(out)):
        raise InputError(f"QPProblem.{name}[{int(np.flatnonzero(~np.isfinite(out))[0])}]: not finite")
    if np.any(np.isnan(out)):
        raise InputError(f"QPProblem.{name}[{int(np.flatnonzero(np.isnan(out))[0])}]: NaN")
    return out


@dataclass(frozen=True)
class QPProblem:
    r"""A convex quadratic program.

    .. math::

        \min_x \tfrac12 x^T P x + q^T x \quad\text{s.t.}\quad
        A x = b,\; G x \le h,\; lb \le x \le ub

    Attributes
    ----------
    P : csr_matrix (N, N)
        Symmetric positive semi-definite (the full matrix, both triangles).
    q : ndarray (N,)
    A, b : csr_matrix (p, N), ndarray (p,)
        Equality rows (``p`` may be 0).
    G, h : csr_matrix (r, N), ndarray (r,)
        Inequality rows ``G x <= h`` (``r`` may be 0).
    lb, ub : ndarray (N,)
        Variable bounds; ``-inf`` / ``inf`` where absent.
    """

    P: sp.csr_matrix
    q: np.ndarray
    A: sp.csr_matrix = field(default=None)  # type: ignore[assignment,arg-type]
    b: np.ndarray = field(default=None)  # type: ignore[assignment,arg-type]
    G: sp.csr_matrix = field(default=None)  # type: ignore[assignment,arg-type]
    h: np.ndarray = field(default=None)  # type: ignore[assignment,arg-type]
    lb: np.ndarray = field(default=None)  # type: ignore[assignment,arg-type]
    ub: np.ndarray = field(default=None)  # type: ignore[assignment,arg-type]

    def __post_init__(self) -> None:
        q = _as_vec(self.q, np.size(self.q), "q")
        N = q.shape[0]
        P = _as_csr(self.P, N, "P")
        if P.shape != (N, N):
            raise InputError(f"QPProblem.P: expected shape ({N}, {N}), got {P.shape}")
        if P.nnz and not np.all(np.isfinite(P.data)):
            raise InputError("QPProblem.P: holds a non-finite entry")
        A = _as_csr(self.A, N, "A")
        G = _as_csr(self.G, N, "G")
        for name, M in (("A", A), ("G", G)):
            if M.nnz and not np.all(np.isfinite(M.data)):
                raise InputError(f"QPProblem.{name}: holds a non-finite entry")
        b = _as_vec(self.b, A.shape[0], "b")
        h = _as_vec(self.h, G.shape[0], "h")
        lb = _as_vec(self.lb, N, "lb", -np.inf, finite=False)
        ub = _as_vec(self.ub, N, "ub", np.inf, finite=False)
        if np.any(lb > ub):
            i = int(np.flatnonzero(lb > ub)[0])
            raise InputError(f"QPProblem: lb[{i}] = {lb[i]} > ub[{i}] = {ub[i]}")
        for name, value in (("P", P), ("q", q), ("A", A), ("b", b), ("G", G), ("h", h), ("lb", lb), ("ub", ub)):
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        """Number of variables N."""
        return int(self.q.shape[0])

    @property
    def has_bounds(self) -> bool:
        return bool(np.any(np.isfinite(self.lb)) or np.any(np.isfinite(self.ub)))

    def objective(self, x: np.ndarray) -> float:
        """``1/2 x^T P x + q^T x``."""
        return float(0.5 * x @ (self.P @ x) + self.q @ x)

    def residuals(self, x: np.ndarray) -> tuple[float, float]:
        """Largest equality residual ``|A x - b|`` and largest inequality/bound violation."""
        eq = float(np.max(np.abs(self.A @ x - self.b))) if self.A.shape[0] else 0.0
        viol = 0.0
        if self.G.shape[0]:
            viol = max(viol, float(np.max(self.G @ x - self.h)))
        viol = max(viol, float(np.max(self.lb - x, initial=0.0)), float(np.max(x - self.ub, initial=0.0)))
        return eq, max(viol, 0.0)

    def stacked_inequalities(self) -> tuple[sp.csr_matrix, np.ndarray]:
        """``G`` and ``h`` with the finite bounds appended as rows (for backends without bounds)."""
        I = sp.identity(self.n, format="csr")
        lo = np.flatnonzero(np.isfinite(self.lb))
        hi = np.flatnonzero(np.isfinite(self.ub))
        G = sp.vstack([self.G, I[hi], -I[lo]], format="csr")
        h = np.concatenate([self.h, self.ub[hi], -self.lb[lo]])
        return G, h


@dataclass(frozen=True)
class QPResult:
    """The outcome of :func:`larkit.qp.solve_qp`.

    Attributes
    ----------
    status : str
        ``"optimal"`` or ``"infeasible"`` (primal infeasible; ``x`` is then ``None``).
    x : ndarray (N,) or None
    objective : float
        ``nan`` when infeasible.
    backend : str
    iterations : int
    solve_time_s : float
        Wall time of set-up plus solve inside the backend call.
    z : ndarray (r,) or None
        Multipliers of ``G x <= h`` (>= 0) when the backend reports them.
    message : str
    """

    status: str
    x: np.ndarray | None
    objective: float
    backend: str
    iterations: int = 0
    solve_time_s: float = 0.0
    z: np.ndarray | None = None
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "optimal"
