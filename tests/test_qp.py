"""larkit.qp: every backend against cvxpy on seeded random QPs; failures wrapped; Schur fast path."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from larkit.errors import InputError, SolverError
from larkit.qp import BACKENDS, QPProblem, QPResult, solve_qp
from larkit.qp.schur import SchurQP

GENERAL = ["clarabel", "piqp", "piqp-dense", "daqp", "schur", "auto"]


def random_qp(seed: int, N: int = 40, p: int = 4, r: int = 30, bounds: bool = True) -> QPProblem:
    """A feasible strictly convex QP of the motion step's shape: P = R^T R + eps I."""
    rng = np.random.default_rng(seed)
    R = sp.random(int(1.5 * N), N, density=0.1, random_state=seed)
    P = (R.T @ R + 1e-3 * sp.identity(N)).tocsr()
    x_feas = rng.normal(size=N) * 0.5
    A = sp.csr_matrix(rng.normal(size=(p, N)))
    G = sp.csr_matrix(rng.normal(size=(r, N)))
    h = G @ x_feas + rng.random(r) * 0.2  # x_feas satisfies every row
    lb, ub = (x_feas - 1.0, x_feas + 1.0) if bounds else (None, None)
    return QPProblem(P, rng.normal(size=N) * 3, A, A @ x_feas, G, h, lb, ub)


@pytest.fixture(scope="module")
def references() -> dict[int, QPResult]:
    return {seed: solve_qp(random_qp(seed), "cvxpy") for seed in range(6)}


@pytest.mark.parametrize("backend", GENERAL)
@pytest.mark.parametrize("seed", range(6))
def test_backends_match_cvxpy(backend: str, seed: int, references: dict[int, QPResult]) -> None:
    prob = random_qp(seed)
    ref = references[seed]
    res = solve_qp(prob, backend)
    assert res.ok and ref.ok
    eq, viol = prob.residuals(res.x)
    assert eq < 1e-7 and viol < 1e-7
    # Strictly convex: the minimiser is unique, so x itself must agree, not only the cost.
    assert abs(res.objective - ref.objective) <= 1e-6 * max(1.0, abs(ref.objective))
    assert np.allclose(res.x, ref.x, atol=1e-5)


@pytest.mark.parametrize("backend", GENERAL)
def test_equality_only_matches_kkt_solve(backend: str) -> None:
    prob = random_qp(11, r=0, bounds=False)
    K = sp.bmat([[prob.P, prob.A.T], [prob.A, None]]).toarray()
    x = np.linalg.solve(K, np.concatenate([-prob.q, prob.b]))[: prob.n]
    assert np.allclose(solve_qp(prob, backend).x, x, atol=1e-7)


@pytest.mark.parametrize("backend", [*GENERAL, "cvxpy"])
def test_infeasible_is_reported_not_raised(backend: str) -> None:
    N = 10
    G = sp.csr_matrix(np.vstack([np.eye(N)[:1], -np.eye(N)[:1]]))
    h = np.array([-1.0, -1.0])  # x0 <= -1 and x0 >= 1
    res = solve_qp(QPProblem(sp.identity(N), np.zeros(N), G=G, h=h), backend)
    assert res.status == "infeasible" and res.x is None


def test_backend_failure_is_wrapped() -> None:
    from larkit.qp import clarabel_backend

    with pytest.raises(SolverError, match="clarabel"):
        clarabel_backend.solve(random_qp(3, N=80, r=60), max_iter=1)


def test_claimed_optimum_is_checked(monkeypatch: pytest.MonkeyPatch) -> None:
    prob = random_qp(2)

    def liar(problem: QPProblem, tol: float) -> QPResult:
        return QPResult("optimal", np.full(problem.n, 1e3), 0.0, "liar")

    monkeypatch.setitem(BACKENDS, "liar", liar)
    with pytest.raises(SolverError, match="residuals"):
        solve_qp(prob, "liar")


def test_bad_input() -> None:
    with pytest.raises(InputError, match="unknown backend"):
        solve_qp(random_qp(0), "nope")
    with pytest.raises(InputError, match=r"QPProblem\.A"):
        QPProblem(sp.identity(3), np.zeros(3), A=np.ones((1, 4)), b=np.zeros(1))
    with pytest.raises(InputError, match=r"q\[1\]"):
        QPProblem(sp.identity(3), np.array([0.0, np.nan, 0.0]))
    with pytest.raises(InputError, match="lb"):
        QPProblem(sp.identity(2), np.zeros(2), lb=np.ones(2), ub=np.zeros(2))


def test_piqp_upper_triangle_pitfall_is_handled() -> None:
    """Given the full P, PIQP sparse silently fails; the wrapper passes triu(P) and agrees."""
    prob = random_qp(5, N=60, r=40)
    assert np.allclose(solve_qp(prob, "piqp").x, solve_qp(prob, "clarabel").x, atol=1e-6)


@pytest.mark.parametrize("seed", range(8))
def test_schur_incremental_rows_and_warm_start(seed: int) -> None:
    """Adding rows in two batches with the first working set as warm start gives the cold answer."""
    prob = random_qp(seed, N=50, r=40, bounds=False)
    qp = SchurQP(prob.P, prob.q, prob.A, prob.b)
    first = qp.solve(prob.G[:20], prob.h[:20], keys=np.arange(20))
    assert first is not None
    both = qp.solve(prob.G, prob.h, keys=np.arange(40), warm=first[2])
    assert both is not None
    ref = solve_qp(prob, "clarabel")
    assert np.allclose(both[0], ref.x, atol=1e-6)
    # complementarity: multipliers only on rows at their bound
    slack = prob.h - prob.G @ both[0]
    assert np.all(both[1] >= 0) and np.all(np.abs(both[1] * slack) < 1e-8)


@pytest.mark.parametrize("cholmod", [True, False])
def test_schur_large_sparse_path(cholmod: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    from larkit.qp import schur

    monkeypatch.setattr(schur, "USE_CHOLMOD", cholmod)
    prob = random_qp(7, N=700, p=6, r=200, bounds=False)
    qp = SchurQP(prob.P, prob.q, prob.A, prob.b)
    assert qp._F.kind == ("cholmod" if cholmod else "splu")
    out = qp.solve(prob.G, prob.h)
    assert out is not None
    assert np.allclose(out[0], solve_qp(prob, "clarabel").x, atol=1e-5)


@pytest.mark.parametrize("seed", range(4))
def test_schur_eliminates_held_coordinates(seed: int) -> None:
    """Single-entry rows (contacts) with non-zero right-hand sides, plus dense rows."""
    prob = random_qp(seed, N=60, p=3, r=30, bounds=False)
    rng = np.random.default_rng(seed)
    held = rng.choice(60, 12, replace=False)
    Ah = sp.csr_matrix((2.0 * np.ones(12), (np.arange(12), held)), shape=(12, 60))
    A = sp.vstack([Ah, prob.A], format="csr")
    x_feas = np.linalg.lstsq(A.toarray(), np.concatenate([rng.normal(size=12), prob.b]), rcond=None)[0]
    h = prob.G @ x_feas + 0.1
    full = QPProblem(prob.P, prob.q, A, A @ x_feas, prob.G, h)
    out = SchurQP(full.P, full.q, full.A, full.b).solve(full.G, full.h)
    assert out is not None
    assert np.allclose(out[0], solve_qp(full, "clarabel").x, atol=1e-6)


def test_schur_rejects_inconsistent_holds() -> None:
    A = sp.csr_matrix(np.array([[1.0, 0, 0], [2.0, 0, 0]]))
    with pytest.raises(np.linalg.LinAlgError):
        SchurQP(sp.identity(3), np.zeros(3), A, np.array([1.0, 1.0]))
    res = solve_qp(QPProblem(sp.identity(3), np.zeros(3), A, np.array([1.0, 1.0])), "schur")
    assert res.status == "infeasible"


def test_factor_cache_reuse_and_refactor() -> None:
    """A cached factor of a similar matrix preconditions CG; of a very different one, CG
    stalls and the matrix is refactorised; both give the direct answer."""
    from larkit.qp.schur import FactorCache

    prob = random_qp(3, N=700, p=4, r=100, bounds=False)
    direct = SchurQP(prob.P, prob.q, prob.A, prob.b).solve(prob.G, prob.h)
    assert direct is not None
    rng = np.random.default_rng(0)
    for spread, max_iter, expect_refactor in ((1e-4, 25, False), (3.0, 3, True)):
        cache = FactorCache(max_iter=max_iter)
        P_old = prob.P.tolil()
        P_old.setdiag(prob.P.diagonal() * np.exp(spread * np.abs(rng.normal(size=prob.n))))  # same pattern, SPD
        P_old = P_old.tocsr()
        SchurQP(P_old, prob.q, prob.A, prob.b, cache=cache)
        out = SchurQP(prob.P, prob.q, prob.A, prob.b, cache=cache).solve(prob.G, prob.h)
        assert out is not None and np.allclose(out[0], direct[0], atol=1e-8)
        assert cache.stats["reuses"] == 1
        assert (cache.stats["factorisations"] == 2) == expect_refactor


def test_lapack_cholesky_equals_scipy_cho_factor() -> None:
    """The direct dpotrf/dpotrs calls give scipy.linalg.cho_factor/cho_solve's results
    bit for bit (same LAPACK routines); not positive definite raises LinAlgError."""
    import scipy.linalg

    from larkit.qp.schur import _cho_factor, _cho_solve

    rng = np.random.default_rng(3)
    for n in (1, 3, 40, 101):
        M = rng.normal(size=(n, n))
        S = M @ M.T + 0.1 * np.eye(n)
        c = _cho_factor(S)
        ref = scipy.linalg.cho_factor(S, check_finite=False)
        assert np.array_equal(np.triu(c), np.triu(ref[0]))
        for B in (rng.normal(size=n), rng.normal(size=(n, 4)), np.zeros((n, 0))):
            x = _cho_solve(c, B)
            assert x.shape == B.shape
            assert np.array_equal(x, scipy.linalg.cho_solve(ref, B, check_finite=False))
    with pytest.raises(np.linalg.LinAlgError):
        _cho_factor(-np.eye(3))
