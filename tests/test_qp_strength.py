"""The own QP solver's strength (issue 22): properties the mutants of ``qp/schur.py`` broke.

Every expected value comes from an independent computation: a second solver (clarabel,
daqp), the KKT conditions evaluated directly, or a dense linear solve. The ``"schur"``
backend of :func:`larkit.qp.solve_qp` falls back to a general solver when the fast path
returns ``None``, so these tests call :func:`larkit.qp.schur.solve` and
:class:`~larkit.qp.schur.SchurQP` directly: a fallback must not hide a broken fast path.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import scipy.sparse as sp

from larkit.qp import QPProblem, solve_qp
from larkit.qp import schur as schur_mod
from larkit.qp.schur import FactorCache, SchurQP


def random_qp(seed: int, N: int = 30, p: int = 3, r: int = 25, bounds: bool = True) -> QPProblem:
    """A feasible strictly convex QP (P = R^T R + eps I) with some rows active at the optimum."""
    rng = np.random.default_rng(seed)
    R = sp.random(int(1.5 * N), N, density=0.15, random_state=seed)
    P = (R.T @ R + 1e-2 * sp.identity(N)).tocsr()
    x_feas = rng.normal(size=N) * 0.5
    A = sp.csr_matrix(rng.normal(size=(p, N)))
    G = sp.csr_matrix(rng.normal(size=(r, N)))
    h = G @ x_feas + rng.random(r) * 0.2
    lb, ub = (x_feas - 0.3, x_feas + 0.3) if bounds else (None, None)
    return QPProblem(P, rng.normal(size=N) * 3, A, A @ x_feas, G, h, lb, ub)


def kkt_residual(prob: QPProblem, x: np.ndarray, z_all: np.ndarray) -> float:
    """Stationarity residual ``|P x + q + G_s^T z + A^T y|`` minimised over the equality
    multipliers ``y`` (least squares), with ``G_s`` the stacked inequalities and bounds."""
    G, _ = prob.stacked_inequalities()
    g = prob.P @ x + prob.q + G.T @ z_all
    AT = prob.A.T.toarray()
    if AT.shape[1]:
        y = np.linalg.lstsq(AT, -g, rcond=None)[0]
        g = g + AT @ y
    return float(np.max(np.abs(g)))


@pytest.mark.parametrize("seed", range(6))
def test_backend_entry_is_the_fast_path_and_certifies_kkt(seed: int) -> None:
    """``schur.solve`` returns its own answer (backend ``schur``): clarabel's optimum, the
    multipliers of ``G`` only (not of the bounds), the working set size as iterations, and
    the KKT conditions hold with the full multiplier vector."""
    prob = random_qp(seed)
    G, h = prob.stacked_inequalities()
    t0 = time.perf_counter()
    res = schur_mod.solve(prob)
    elapsed = time.perf_counter() - t0
    assert res is not None and res.ok and res.backend == "schur"
    ref = solve_qp(prob, "clarabel")
    np.testing.assert_allclose(res.x, ref.x, atol=1e-6)
    assert res.objective == pytest.approx(prob.objective(res.x), abs=1e-12)
    assert res.z is not None and res.z.shape == (prob.G.shape[0],)
    np.testing.assert_allclose(res.z, ref.z, atol=1e-5)
    # the full multipliers (G rows, then the bounds) from the solver itself
    qp = SchurQP(prob.P, prob.q, prob.A, prob.b)
    out = qp.solve(G, h)
    assert out is not None
    x, z, work = out
    assert z.shape == (G.shape[0],) and np.all(z >= 0)
    np.testing.assert_array_equal(z[: prob.G.shape[0]], res.z)
    assert kkt_residual(prob, x, z) < 1e-7
    slack = h - G @ x
    assert np.all(slack >= -1e-9) and np.max(np.abs(z * slack)) < 1e-8  # complementarity
    assert res.iterations == len(work) == int(np.count_nonzero(z)) > 0
    assert set(work) == set(np.flatnonzero(z).tolist())
    assert 0.0 <= res.solve_time_s <= elapsed


def test_backend_entry_respects_the_tolerance() -> None:
    """min 1/2 |x|^2 - x_0 s.t. x_0 <= 0.9: unconstrained optimum (1, 0) violates the row by
    0.1. With tol = 0.5 that is accepted as it is; with the default the row enters, x_0 =
    0.9 and its multiplier is 0.1 (stationarity x_0 - 1 + z = 0), by hand."""
    prob = QPProblem(sp.identity(2, format="csr"), np.array([-1.0, 0.0]), G=sp.csr_matrix([[1.0, 0.0]]), h=[0.9])
    loose = schur_mod.solve(prob, tol=0.5)
    assert loose is not None and loose.iterations == 0
    np.testing.assert_allclose(loose.x, [1.0, 0.0], atol=1e-15)
    tight = schur_mod.solve(prob)
    assert tight is not None and tight.iterations == 1
    np.testing.assert_allclose(tight.x, [0.9, 0.0], atol=1e-12)
    np.testing.assert_allclose(tight.z, [0.1], atol=1e-12)
    assert tight.objective == pytest.approx(0.5 * 0.81 - 0.9, abs=1e-12)


def test_backend_entry_returns_none_when_it_cannot_certify() -> None:
    """Dependent, inconsistent equality rows (x_0 + x_1 = 1 and = 1.5): the fast path
    declines (None), it never guesses; the general backend finds the problem infeasible."""
    A = sp.csr_matrix(np.array([[1.0, 1.0, 0.0], [2.0, 2.0, 0.0]]))
    prob = QPProblem(sp.identity(3, format="csr"), np.ones(3), A, np.array([1.0, 3.0]))
    assert schur_mod.solve(prob) is None
    assert solve_qp(prob, "schur").status == "infeasible"


def test_a_new_factor_cache_holds_nothing() -> None:
    cache = FactorCache()
    assert cache.factor is None and cache.key is None
    assert cache.stats == {"factorisations": 0, "reuses": 0, "cg_iterations": 0}
    assert cache.max_iter == 25 and cache.rtol == 1e-12  # the documented defaults
    custom = FactorCache(max_iter=7, rtol=1e-6)
    assert isinstance(custom.max_iter, int) and custom.max_iter == 7 and custom.rtol == 1e-6


def test_factor_cache_counts_every_reuse_and_keeps_the_fresh_factor() -> None:
    """Three solves of one pattern: one factorisation, two reuses (kind ``pcg``), CG
    iterations counted; after a stall the fresh factor is what the cache keeps."""
    base = random_qp(4, N=600, p=3, r=40, bounds=False)
    direct = SchurQP(base.P, base.q, base.A, base.b).solve(base.G, base.h)
    assert direct is not None
    cache = FactorCache()
    rng = np.random.default_rng(1)
    for i in range(3):
        P = base.P.tolil()
        P.setdiag(base.P.diagonal() * (1 + 1e-4 * rng.random(base.n)))
        qp = SchurQP(P.tocsr() if i < 2 else base.P, base.q, base.A, base.b, cache=cache)
        assert qp._F.kind == ("pcg" if i else ("cholmod" if schur_mod.USE_CHOLMOD else "splu"))
    assert cache.stats["factorisations"] == 1 and cache.stats["reuses"] == 2 and cache.stats["cg_iterations"] > 0
    out = qp.solve(base.G, base.h)
    assert out is not None and np.allclose(out[0], direct[0], atol=1e-8)
    # a stall (max_iter 1 from a very different factor): refactorised, and that factor kept
    stall = FactorCache(max_iter=1)
    far = base.P.tolil()
    far.setdiag(base.P.diagonal() * np.exp(3.0 * np.abs(rng.normal(size=base.n))))
    SchurQP(far.tocsr(), base.q, base.A, base.b, cache=stall)
    qp2 = SchurQP(base.P, base.q, base.A, base.b, cache=stall)
    assert stall.stats["factorisations"] == 2
    assert stall.factor is qp2._F.fresh and stall.factor is not None
    # the kept factor is base.P's own: the next solve with it needs no refactorisation
    qp3 = SchurQP(base.P, base.q, base.A, base.b, cache=stall)
    assert stall.stats["factorisations"] == 2 and stall.stats["reuses"] == 2
    np.testing.assert_allclose(qp3.x0, qp2.x0, atol=1e-9)


def test_cg_iterations_are_counted_and_start_from_the_old_factor(monkeypatch: pytest.MonkeyPatch) -> None:
    """The cache's ``cg_iterations`` is the number of CG iterations run (counted here by a
    wrapper round scipy's cg, an independent counter); with the old factor of the very same
    matrix, CG starts at the old factor's solution, which is exact: zero iterations."""
    import scipy.sparse.linalg as spla

    real_cg = spla.cg
    counted = [0]

    def counting_cg(*args, callback=None, **kw):
        def cb(xk):
            counted[0] += 1
            if callback is not None:
                callback(xk)

        return real_cg(*args, callback=cb, **kw)

    monkeypatch.setattr(schur_mod.spla, "cg", counting_cg)
    base = random_qp(5, N=600, p=3, r=10, bounds=False)
    same = FactorCache()
    SchurQP(base.P, base.q, base.A, base.b, cache=same)
    SchurQP(base.P, base.q, base.A, base.b, cache=same)
    assert same.stats["reuses"] == 1 and same.stats["cg_iterations"] == 0 == counted[0]
    near = FactorCache()
    rng = np.random.default_rng(2)
    P = base.P.tolil()
    P.setdiag(base.P.diagonal() * (1 + 1e-3 * rng.random(base.n)))
    SchurQP(P.tocsr(), base.q, base.A, base.b, cache=near)
    qp = SchurQP(base.P, base.q, base.A, base.b, cache=near)
    assert near.stats["cg_iterations"] == counted[0] > 0
    before = counted[0]
    out = qp.solve(base.G, base.h)  # more solves through the same CG path
    assert out is not None
    assert near.stats["cg_iterations"] == counted[0] >= before
