r"""A dual active-set QP solver on a factorised KKT matrix (Schur complement updates).

The motion step's QPs share one structure: a strictly convex quadratic with equality rows
(contacts, centre of mass), and many inequality rows of which few are active. This solver
factorises the equality-constrained KKT matrix once,

.. math::

    K = \begin{bmatrix} P & A^T \\ A & 0 \end{bmatrix},

starts from its solution ``x0`` (the least-squares step of eq. 13 without inequalities),
and then, like Goldfarb-Idnani, repeatedly adds the most violated inequality to a working
set ``W``. With ``Y_W`` the first block of ``K^{-1} [G_W^T; 0]`` (one sparse solve per row
that ever enters ``W``), ``x(lam) = x0 - Y_W lam`` and the multipliers solve the small
dense non-negative problem ``min 1/2 lam^T S lam - c^T lam, lam >= 0`` with
``S = G_W Y_W``, ``c = G_W x0 - h_W`` (Lawson-Hanson active set). Rows added in a later
round keep the old multipliers as a warm start, and the factorisation is reused.

The solver never declares a problem infeasible: when it cannot certify an optimum (a
singular working set, an iteration limit, a residual above tolerance) it returns ``None``
and the caller falls back to a general backend, which decides.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ._problem import QPProblem, QPResult

__all__ = ["SchurQP", "solve"]

#: KKT systems up to this order are factorised densely (LU): faster than SuperLU below it.
DENSE_MAX = 600


class SchurQP:
    """Equality-constrained KKT factorisation plus an incremental inequality working set.

    Parameters
    ----------
    P : sparse (N, N)
        Symmetric positive definite on the null space of A.
    q : ndarray (N,)
    A : sparse (p, N), full row rank
    b : ndarray (p,)

    Raises
    ------
    numpy.linalg.LinAlgError
        When K is singular (A rank deficient); callers fall back to a general backend.
    """

    def __init__(self, P: sp.spmatrix, q: np.ndarray, A: sp.spmatrix, b: np.ndarray) -> None:
        self.N = int(P.shape[0])
        self.p = int(A.shape[0])
        K = sp.bmat([[P, A.T], [A, None]], format="csc")
        self.dense = K.shape[0] <= DENSE_MAX
        if self.dense:
            Kd = K.toarray()
            lu, piv = scipy.linalg.lu_factor(Kd, check_finite=False)
            if not np.all(np.isfinite(lu)) or np.min(np.abs(np.diag(lu))) <= 1e-13 * max(1.0, np.abs(Kd).max()):
                raise np.linalg.LinAlgError("KKT matrix is singular")
            self._lu = (lu, piv)
        else:
            try:
                # Symmetric ordering and no pivoting beyond the diagonal where possible, as for a
                # quasi-definite matrix; SuperLU still pivots when it must.
                self._splu = spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.01)
            except RuntimeError as exc:  # "Factor is exactly singular"
                raise np.linalg.LinAlgError(str(exc)) from None
        rhs = np.concatenate([-np.asarray(q, float), np.asarray(b, float)])
        self.x0 = self._solve(rhs)[: self.N]
        self._Y: dict[int, np.ndarray] = {}

    def _solve(self, rhs: np.ndarray) -> np.ndarray:
        if self.dense:
            return scipy.linalg.lu_solve(self._lu, rhs, check_finite=False)
        return self._splu.solve(rhs)

    def _columns(self, G: sp.csr_matrix, rows: np.ndarray, keys: np.ndarray) -> np.ndarray:
        """``Y`` columns (N, len(rows)) for the given rows of G, cached under ``keys``."""
        missing = [i for i, k in enumerate(keys) if int(k) not in self._Y]
        if missing:
            B = np.zeros((self.N + self.p, len(missing)))
            B[: self.N] = G[rows[missing]].toarray().T
            Ynew = self._solve(B)[: self.N]
            if Ynew.ndim == 1:
                Ynew = Ynew[:, None]
            for c, i in enumerate(missing):
                self._Y[int(keys[i])] = Ynew[:, c]
        return np.stack([self._Y[int(k)] for k in keys], axis=1) if len(keys) else np.zeros((self.N, 0))

    def solve(
        self,
        G: sp.csr_matrix,
        h: np.ndarray,
        *,
        keys: np.ndarray | None = None,
        warm: dict[int, float] | None = None,
        tol: float = 1e-9,
        max_iter: int | None = None,
    ) -> tuple[np.ndarray, np.ndarray, dict[int, float]] | None:
        """Minimise subject to the equalities and ``G x <= h``.

        Parameters
        ----------
        G, h : csr (r, N), ndarray (r,)
        keys : ndarray of int (r,), optional
            Stable identifiers of the rows, so cached columns and multipliers carry over
            between calls that add rows (default ``arange(r)``).
        warm : dict key -> multiplier, optional
            Working set of a previous call.
        tol : float
            Largest accepted violation of a row (in the units of h).

        Returns
        -------
        (x, z, working) or None
            ``x (N,)``, multipliers ``z (r,)`` and the working set ``{key: multiplier}``;
            ``None`` when no optimum could be certified (call a general backend).
        """
        r = G.shape[0]
        keys = np.arange(r) if keys is None else np.asarray(keys)
        pos = {int(k): i for i, k in enumerate(keys)}
        F: list[int] = [pos[k] for k in (warm or {}) if k in pos]
        lam = np.array([warm[int(keys[i])] for i in F]) if warm else np.zeros(0)
        max_iter = max_iter or 3 * r + 20
        Gx0 = G @ self.x0
        x = self.x0
        if F:
            x = self.x0 - self._columns(G, np.array(F), keys[F]) @ lam
        for _ in range(max_iter):
            slack = h - G @ x
            if F:
                slack[F] = np.inf  # rows of the working set are held at equality
            j = int(np.argmin(slack)) if r else -1
            if r == 0 or slack[j] >= -tol:
                z = np.zeros(r)
                z[F] = lam
                # Verify the optimum: every multiplier non-negative, every row satisfied.
                if np.all(lam >= -1e-12) and (r == 0 or np.max(G @ x - h) <= tol):
                    return x, z, {int(keys[i]): float(v) for i, v in zip(F, lam, strict=True)}
                return None
            F.append(j)
            lam = np.append(lam, 0.0)
            # Lawson-Hanson inner loop on the dual: keep lam >= 0 while solving S_FF lam = c_F.
            for _inner in range(len(F) + 5):
                Fa = np.array(F)
                Y = self._columns(G, Fa, keys[Fa])
                S = G[Fa] @ Y
                S = 0.5 * (S + S.T)
                c = Gx0[Fa] - h[Fa]
                try:
                    cf = scipy.linalg.cho_factor(S + 1e-14 * max(1.0, float(np.max(np.diag(S)))) * np.eye(len(F)))
                except np.linalg.LinAlgError:
                    return None  # dependent working set: let a general solver decide
                znew = scipy.linalg.cho_solve(cf, c)
                if np.all(znew > 0):
                    lam = znew
                    break
                neg = znew <= 0
                with np.errstate(divide="ignore", invalid="ignore"):
                    ratio = np.where(neg, lam / (lam - znew), np.inf)
                alpha = float(np.min(ratio))
                lam = lam + alpha * (znew - lam)
                keep = lam > 1e-14 * max(1.0, float(np.max(lam, initial=0.0)))
                keep[int(np.argmin(ratio))] = False
                F = [f for f, k in zip(F, keep, strict=True) if k]
                lam = lam[keep]
                if not F:
                    break
            else:
                return None
            if not np.all(np.isfinite(lam)):
                return None
            x = self.x0 - (self._columns(G, np.array(F), keys[np.array(F)]) @ lam if F else 0.0)
        return None


def solve(problem: QPProblem, *, tol: float = 1e-9) -> QPResult | None:
    """Backend entry point: ``None`` when the fast path cannot certify (caller falls back)."""
    t0 = time.perf_counter()
    G, h = problem.stacked_inequalities()
    try:
        qp = SchurQP(problem.P, problem.q, problem.A, problem.b)
    except np.linalg.LinAlgError:
        return None
    out = qp.solve(G, h, tol=tol)
    if out is None:
        return None
    x, z, work = out
    return QPResult(
        "optimal", x, problem.objective(x), "schur", len(work), time.perf_counter() - t0, z[: problem.G.shape[0]]
    )
