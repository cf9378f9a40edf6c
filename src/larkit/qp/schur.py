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

Variables held by single-entry equality rows (contacts) are eliminated first, and the
remaining equality rows enter through a small Schur complement, so the matrix factorised is
the reduced Hessian ``P_ff`` (sparse Cholesky), not the indefinite KKT matrix.

The solver never declares a problem infeasible: when it cannot certify an optimum (a
singular working set, an iteration limit, an inequality or equality residual above
tolerance) it returns ``None``
and the caller falls back to a general backend, which decides.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg.lapack import dpotrf, dpotrs

from ..tolerances import TOL
from ._problem import QPProblem, QPResult

__all__ = ["FactorCache", "SchurQP", "solve"]

#: Reduced Hessians up to this order are factorised densely (Cholesky, LAPACK).
DENSE_MAX = 500
#: Use CHOLMOD (cvxopt) for large reduced Hessians when it is installed.
USE_CHOLMOD = True


def _cho_factor(a: np.ndarray) -> np.ndarray:
    """Upper Cholesky factor (LAPACK ``dpotrf``, the routine and arguments of
    ``scipy.linalg.cho_factor(a, check_finite=False)``, without its wrappers' ~10 us)."""
    c, info = dpotrf(np.asarray(a, dtype=np.float64), lower=0, clean=0)
    if info != 0:
        raise np.linalg.LinAlgError(f"not positive definite (dpotrf info {info})")
    return c


def _cho_solve(c: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A^{-1} b`` from :func:`_cho_factor` (``dpotrs``, as ``scipy.linalg.cho_solve``)."""
    x, info = dpotrs(c, np.asarray(b, dtype=np.float64), lower=0)
    if info != 0:
        raise ValueError(f"dpotrs: illegal argument {-info}")
    return x


class _SPDFactor:
    """Cholesky-type factorisation of a sparse SPD matrix: dense LAPACK when small, CHOLMOD
    (through cvxopt, when installed: about 4x faster than SuperLU on 3D lattices) or SuperLU
    in symmetric mode otherwise."""

    def __init__(self, P: sp.spmatrix | np.ndarray) -> None:
        self.n = int(P.shape[0])
        self.kind = "dense"
        if self.n <= DENSE_MAX:
            self._cho = _cho_factor(P.toarray() if sp.issparse(P) else P)  # type: ignore[union-attr]
            return
        try:
            import cvxopt
            import cvxopt.cholmod as chm
        except ImportError:
            chm = None
        if not USE_CHOLMOD:
            chm = None
        if chm is not None:
            C = sp.coo_matrix(sp.tril(P))
            M = cvxopt.spmatrix(C.data, C.row.astype(int), C.col.astype(int), (self.n, self.n))
            try:
                F = chm.symbolic(M, uplo="L")
                chm.numeric(M, F)
            except ArithmeticError as exc:
                raise np.linalg.LinAlgError(f"not positive definite ({exc})") from None
            self._cvx, self._chm, self._F, self.kind = cvxopt, chm, F, "cholmod"
            return
        try:
            lu = spla.splu(
                sp.csc_matrix(P), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
            )
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise np.linalg.LinAlgError(str(exc)) from None
        d = np.abs(lu.U.diagonal())
        if not np.all(np.isfinite(d)) or d.min() <= TOL.qp_pivot_rtol * d.max():
            raise np.linalg.LinAlgError("not positive definite (tiny pivot)")
        self._lu, self.kind = lu, "splu"

    def solve(self, B: np.ndarray) -> np.ndarray:
        if self.kind == "dense":
            return _cho_solve(self._cho, B)
        if self.kind == "cholmod":
            X = self._cvx.matrix(np.asfortranarray(B, dtype=np.float64))
            self._chm.solve(self._F, X)
            return np.asarray(X).reshape(B.shape)
        return self._lu.solve(B)


class FactorCache:
    """The last factorisation of a reduced Hessian, kept to precondition the next one (opt-in).

    Between two motion steps of one robot ``P_ff`` changes by O(dt): the previous Cholesky
    factor is then an excellent preconditioner, and conjugate gradients converge in a few
    iterations (6 to ``rtol = 1e-12`` on a 10,000-actuator lattice, about 5x cheaper than
    refactorising). When CG does not converge within ``max_iter`` the matrix is
    refactorised on the spot and the new factor is kept. Only used above
    :data:`DENSE_MAX` free variables and when the sparsity pattern is unchanged.

    Attributes
    ----------
    stats : dict
        ``factorisations``, ``reuses``, ``cg_iterations`` so far.
    """

    def __init__(self, max_iter: int = 25, rtol: float = 1e-12) -> None:
        self.max_iter = int(max_iter)
        self.rtol = float(rtol)
        self.factor: _SPDFactor | None = None
        self.key: tuple | None = None
        self.stats = {"factorisations": 0, "reuses": 0, "cg_iterations": 0}


class _PCGFactor:
    """Solves with ``P`` by CG preconditioned with an older factor; refactorises if CG stalls."""

    def __init__(self, P: sp.spmatrix, cache: FactorCache) -> None:
        self.P = sp.csr_matrix(P)
        self.cache = cache
        self.base = cache.factor
        self.fresh: _SPDFactor | None = None
        self.kind = "pcg"
        cache.stats["reuses"] += 1

    def _refactor(self) -> _SPDFactor:
        self.fresh = _SPDFactor(self.P)
        self.cache.factor = self.fresh
        self.cache.stats["factorisations"] += 1
        return self.fresh

    def solve(self, B: np.ndarray) -> np.ndarray:
        if self.fresh is not None:
            return self.fresh.solve(B)
        B2 = B.reshape(B.shape[0], -1)
        base = self.base
        assert base is not None
        M = spla.LinearOperator(self.P.shape, matvec=lambda v: base.solve(v.reshape(-1, 1)).ravel())
        X = np.zeros_like(B2, dtype=np.float64)
        for k in range(B2.shape[1]):
            count = [0]

            def cb(_xk: np.ndarray, count: list[int] = count) -> None:
                count[0] += 1

            x0 = base.solve(B2[:, k : k + 1]).ravel()
            xk, info = spla.cg(
                self.P, B2[:, k], x0=x0, rtol=self.cache.rtol, atol=0.0, maxiter=self.cache.max_iter, M=M, callback=cb
            )
            self.cache.stats["cg_iterations"] += count[0]
            if info != 0:
                return self._refactor().solve(B)
            X[:, k] = xk
        return X.reshape(B.shape)


class SchurQP:
    """Factorised equality-constrained QP plus an incremental inequality working set.

    Equality rows with one entry (contacts: a coordinate held) fix their variable and are
    eliminated; the reduced Hessian ``P_ff`` over the free variables is factorised once
    (:class:`_SPDFactor`), and the remaining equality rows (e.g. the centre of mass) enter
    through the Schur complement ``S_EE = A_r P_ff^{-1} A_r^T`` (a few rows).

    Parameters
    ----------
    P : sparse (N, N)
        Symmetric, positive definite on the free variables.
    q : ndarray (N,)
    A : sparse (p, N)
    b : ndarray (p,)
    cache : FactorCache, optional
        Reuse the previous call's factorisation as a CG preconditioner when the pattern of
        ``P_ff`` is unchanged (consecutive steps of one robot).

    Raises
    ------
    numpy.linalg.LinAlgError
        ``P_ff`` not positive definite, dependent or inconsistent equality rows; callers
        fall back to a general backend.
    """

    def __init__(
        self, P: sp.spmatrix, q: np.ndarray, A: sp.spmatrix, b: np.ndarray, *, cache: FactorCache | None = None
    ) -> None:
        N = int(P.shape[0])
        self.N = N
        A = A if isinstance(A, sp.csr_matrix) else sp.csr_matrix(A)
        b = np.asarray(b, dtype=np.float64)
        q = np.asarray(q, dtype=np.float64)
        one = np.flatnonzero(np.diff(A.indptr) == 1)
        col = A.indices[A.indptr[one]]
        val = A.data[A.indptr[one]]
        if np.any(val == 0):
            raise np.linalg.LinAlgError("an equality row is zero")
        x_fix = b[one] / val
        fixed = np.full(N, np.nan)
        fixed[col] = x_fix
        if col.size and not np.max(np.abs(fixed[col] - x_fix)) <= TOL.qp_dual_atol:  # (NaN fails too, as in allclose)
            raise np.linalg.LinAlgError("inconsistent held coordinates")
        held = np.zeros(N, dtype=bool)
        held[col] = True
        self.free = np.flatnonzero(~held)
        x_h = np.zeros(N)
        x_h[col] = x_fix
        self.x_held = x_h
        is_rest = np.ones(A.shape[0], dtype=bool)
        is_rest[one] = False
        rest = np.flatnonzero(is_rest)
        P = P if isinstance(P, sp.csr_matrix) else sp.csr_matrix(P)
        small = self.free.size <= DENSE_MAX
        if small:  # dense indexing: cheaper than sparse fancy indexing at these sizes
            A_rest = A.toarray()[rest]
            Pff = P.toarray()[np.ix_(self.free, self.free)]
            A_r = A_rest[:, self.free]
        else:
            A_rest = A[rest] if rest.size < A.shape[0] else A
            Pff = P[self.free][:, self.free]
            A_r = A_rest[:, self.free]
        self._F: _SPDFactor | _PCGFactor
        if cache is not None and self.free.size > DENSE_MAX:
            Ps = sp.csr_matrix(Pff)
            key = (Ps.shape, hash(Ps.indptr.tobytes()), hash(Ps.indices.tobytes()))
            if cache.factor is not None and cache.key == key:
                self._F = _PCGFactor(Ps, cache)
            else:
                self._F = _SPDFactor(Ps)
                cache.factor, cache.key = self._F, key
                cache.stats["factorisations"] += 1
        else:
            self._F = _SPDFactor(Pff)
        q_f = q[self.free] + (P @ x_h)[self.free] if np.any(x_h) else q[self.free]
        b_r = b[rest] - A_rest @ x_h
        self.p = int(rest.size)
        xu = self._F.solve(-q_f)
        if self.p:
            YE = self._F.solve(A_r.T.toarray() if sp.issparse(A_r) else np.ascontiguousarray(A_r.T))  # type: ignore[union-attr]
            YE = YE.reshape(self.free.size, self.p)
            SEE = A_r @ YE
            try:
                self._SEE = _cho_factor(0.5 * (SEE + SEE.T))
            except np.linalg.LinAlgError:
                raise np.linalg.LinAlgError("dependent equality rows") from None
            self._YE, self._Ar = YE, A_r
            xu = xu - YE @ _cho_solve(self._SEE, A_r @ xu - b_r)
        x0 = x_h.copy()
        x0[self.free] = xu
        self.x0 = x0
        self._Y: dict[int, np.ndarray] = {}
        self._A, self._b = A, b  # to verify A x = b in every answer

    def equality_ok(self, x: np.ndarray, tol: float) -> bool:
        """Whether ``|A x - b| <= tol * max(1, |b|)``: a factorisation gone wrong (a CG
        solve stopped early, a near-singular Schur complement) shows here first."""
        if not self._A.shape[0]:
            return True
        res = float(np.max(np.abs(self._A @ x - self._b)))
        return res <= tol * max(1.0, float(np.max(np.abs(self._b))))  # NaN fails too

    def _project(self, B: np.ndarray) -> np.ndarray:
        """Columns ``P_ff^{-1} B`` projected onto the null space of the remaining equality rows."""
        Y = self._F.solve(B).reshape(B.shape)
        if self.p:
            Y = Y - self._YE @ _cho_solve(self._SEE, self._Ar @ Y)
        return Y

    def _columns(
        self, G: sp.csr_matrix, rows: np.ndarray, keys: np.ndarray, Gd: np.ndarray | None = None
    ) -> np.ndarray:
        """``Y`` columns (N, len(rows)) for the given rows of G, cached under ``keys``.

        ``Gd`` is G as a dense array when the caller has it (small problems)."""
        missing = [i for i, k in enumerate(keys) if int(k) not in self._Y]
        if missing:
            sel = rows[missing]
            # rows first, then the free columns of the dense block (sparse column indexing is slow)
            Gf = (Gd[np.ix_(sel, self.free)] if Gd is not None else G[sel].toarray()[:, self.free]).T
            Ynew = self._project(Gf)
            for c, i in enumerate(missing):
                full = np.zeros(self.N)
                full[self.free] = Ynew[:, c]
                self._Y[int(keys[i])] = full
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
            Working set of a previous call (its multipliers are the first iterate; if they do not
            certify the optimum, the call is repeated cold).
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
        F: list[int] = []
        if warm:  # rows of the previous working set that are still present
            wk = np.fromiter(warm.keys(), dtype=np.int64, count=len(warm))
            F = [int(i) for i in np.flatnonzero(np.isin(keys, wk))]
        lam = np.array([warm[int(keys[i])] for i in F]) if (F and warm) else np.zeros(0)
        max_iter = max_iter or 3 * r + 20
        Gd = G.toarray() if self.free.size <= DENSE_MAX and r * self.N <= 2_000_000 else None
        Gx0 = G @ self.x0
        GY: dict[int, np.ndarray] = {}  # key -> G @ Y_key for this call's G: slacks and S by indexing

        def gy(Fa: np.ndarray) -> np.ndarray:
            ks = keys[Fa]
            miss = [i for i, k in enumerate(ks) if int(k) not in GY]
            if miss:
                Yk = self._columns(G, Fa[miss], ks[miss], Gd)
                cols = Gd @ Yk if Gd is not None else G @ Yk
                for c, i in enumerate(miss):
                    GY[int(ks[i])] = cols[:, c]
            return np.stack([GY[int(k)] for k in ks], axis=1)

        def slack_of(F: list[int], lam: np.ndarray) -> np.ndarray:
            return h - Gx0 + (gy(np.array(F)) @ lam if F else 0.0)

        for _ in range(max_iter):
            slack = slack_of(F, lam)
            if F:
                slack[F] = np.inf  # rows of the working set are held at equality
            j = int(np.argmin(slack)) if r else -1
            if r == 0 or slack[j] >= -tol:
                z = np.zeros(r)
                z[F] = lam
                # Verify the optimum: every multiplier non-negative, every row satisfied.
                x = self.x0 - (self._columns(G, np.array(F), keys[np.array(F)], Gd) @ lam if F else 0.0)
                if (
                    np.all(lam >= -TOL.qp_dual_atol)
                    and (r == 0 or np.max(G @ x - h) <= tol)
                    and self.equality_ok(x, tol)
                    and _complementary(G, h, x, F, lam, tol)
                ):
                    return x, z, {int(keys[i]): float(v) for i, v in zip(F, lam, strict=True)}
                # Warm multipliers are taken as they are: stale ones (another h) can pass every
                # check but complementarity. Solve again cold; a cold failure returns None.
                return self.solve(G, h, keys=keys, tol=tol, max_iter=max_iter) if warm else None
            # Add the most violated rows, several at once when many are violated (new
            # multipliers start at 0, which keeps the dual feasible; the inner loop below
            # restores lam >= 0 whatever the batch).
            viol = np.flatnonzero(slack < -tol)
            batch = max(1, min(viol.size, 1 + len(F) // 2, 32))
            add = viol[np.argsort(slack[viol])[:batch]]
            F.extend(int(a) for a in add)
            lam = np.append(lam, np.zeros(add.size))
            # Lawson-Hanson inner loop on the dual: keep lam >= 0 while solving S_FF lam = c_F.
            for _inner in range(len(F) + 5):
                Fa = np.array(F)
                S = gy(Fa)[Fa]
                S = 0.5 * (S + S.T)
                c = Gx0[Fa] - h[Fa]
                try:  # np.linalg.solve: far less call overhead than scipy's cho_factor at these sizes
                    ridge = TOL.qp_pivot_rtol * max(1.0, float(np.max(np.diag(S))))
                    znew = np.linalg.solve(S + ridge * np.eye(len(F)), c)
                except np.linalg.LinAlgError:
                    return None  # dependent working set: let a general solver decide
                if np.all(znew > 0):
                    lam = znew
                    break
                neg = znew <= 0
                with np.errstate(divide="ignore", invalid="ignore"):
                    ratio = np.where(neg, lam / (lam - znew), np.inf)
                alpha = float(np.min(ratio))
                lam = lam + alpha * (znew - lam)
                # Drop the rows the ratio test stopped at (driven to zero from the negative side);
                # rows heading positive stay, even at lam = 0 (a batch just added).
                keep = ~(neg & (lam <= TOL.qp_pivot_rtol * max(1.0, float(np.max(lam, initial=0.0)))))
                keep[int(np.argmin(ratio))] = False
                F = [f for f, k in zip(F, keep, strict=True) if k]
                lam = lam[keep]
                if not F:
                    break
            else:
                return None
            if not np.all(np.isfinite(lam)):
                return None
        return None


def _complementary(G: sp.csr_matrix, h: np.ndarray, x: np.ndarray, F: list[int], lam: np.ndarray, tol: float) -> bool:
    """Complementarity of a candidate optimum: every working-set row (indices ``F`` of the
    rows of ``G``, multipliers ``lam``) with a multiplier above ``qp_dual_atol`` is active,
    ``G_i x >= h_i - tol`` (with the primal check ``G_i x <= h_i + tol``: ``|G_i x - h_i| <= tol``).

    Parameters
    ----------
    G, h : csr (r, N), ndarray (r,)
    x : ndarray (N,)
    F : list of int (k,)
    lam : ndarray (k,)
    tol : float
        In the units of h.
    """
    if not F:
        return True
    rows = np.array(F)[lam > TOL.qp_dual_atol]
    return bool(np.all(G[rows] @ x - h[rows] >= -tol))  # NaN fails too


def solve(problem: QPProblem, *, tol: float = 1e-9) -> QPResult | None:
    """Backend entry point: ``None`` when the fast path cannot certify (caller falls back)."""
    t0 = time.perf_counter()
    G, h = problem.stacked_inequalities()
    try:
        qp = SchurQP(problem.P, problem.q, problem.A, problem.b)
    except np.linalg.LinAlgError:
        return None
    try:
        out = qp.solve(G, h, tol=tol)
    except np.linalg.LinAlgError:  # a refactorisation inside the solve failed
        return None
    if out is None:
        return None
    x, z, work = out
    return QPResult(
        "optimal", x, problem.objective(x), "schur", len(work), time.perf_counter() - t0, z[: problem.G.shape[0]]
    )
