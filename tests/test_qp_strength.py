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


# --- Session 4: survivors of the full run with one rayon thread (out/s4/qp-schur-before.txt) ---


def kkt_x(P: np.ndarray, q: np.ndarray, A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The equality-constrained minimiser by one dense KKT solve (an independent method)."""
    N, p = P.shape[0], A.shape[0]
    K = np.block([[P, A.T], [A, np.zeros((p, p))]])
    return np.linalg.solve(K, np.concatenate([-q, b]))[:N]


def held_problem(seed: int, N: int, n_held: int, p: int, val: float = 1.0):
    """SPD P, single-entry rows ``val * x_i = b_i`` (contacts) and ``p`` dense rows."""
    rng = np.random.default_rng(seed)
    R = sp.random(int(1.5 * N), N, density=min(1.0, 6 / N), random_state=seed)
    P = (R.T @ R + 0.1 * sp.identity(N)).tocsr()
    held = np.sort(rng.choice(N, n_held, replace=False))
    Ah = sp.csr_matrix((val * np.ones(n_held), (np.arange(n_held), held)), shape=(n_held, N))
    A = sp.vstack([Ah, sp.csr_matrix(rng.normal(size=(p, N)))], format="csr")
    b = rng.normal(size=n_held + p)
    return P, rng.normal(size=N), A, b, held


def test_cholesky_failure_names_the_lapack_info() -> None:
    from larkit.qp.schur import _cho_factor

    with pytest.raises(np.linalg.LinAlgError, match=r"^not positive definite \(dpotrf info 2\)$"):
        _cho_factor(np.diag([1.0, -1.0, 1.0]))  # the second leading minor fails


@pytest.mark.parametrize("val", [1.0, -2.5])
@pytest.mark.parametrize("N", [40, 600])
def test_held_coordinates_are_eliminated_by_hand(N: int, val: float) -> None:
    """Single-entry rows (value 1 included) fix their coordinate to ``b / val``; only the
    dense rows stay (``p``); the free set is the rest; ``x0`` is the dense KKT solution.
    N = 600 takes the sparse path (free > DENSE_MAX)."""
    P, q, A, b, held = held_problem(N, N, 12, 3, val)
    qp = SchurQP(P, q, A, b)
    assert qp.N == N and qp.p == 3
    np.testing.assert_array_equal(qp.free, np.setdiff1d(np.arange(N), held))
    expect = np.zeros(N)
    expect[held] = b[:12] / val
    np.testing.assert_array_equal(qp.x_held, expect)
    x = kkt_x(P.toarray(), q, A.toarray(), b)
    np.testing.assert_allclose(qp.x0, x, atol=1e-9 * max(1.0, np.abs(x).max()))
    np.testing.assert_allclose(qp.x0[held], b[:12] / val, rtol=1e-15)


def test_other_sparse_formats_give_the_csr_answer() -> None:
    """P as COO and A as CSC (both "sparse" in the contract), on the sparse path with held
    coordinates and dense rows: the same x0 as the dense KKT solve."""
    P, q, A, b, _ = held_problem(1, 600, 12, 3)
    x = kkt_x(P.toarray(), q, A.toarray(), b)
    for Pm, Am in ((sp.coo_matrix(P), sp.csc_matrix(A)), (P, sp.coo_matrix(A))):
        qp = SchurQP(Pm, q, Am, b)
        assert qp.p == 3
        np.testing.assert_allclose(qp.x0, x, atol=1e-9 * np.abs(x).max())


@pytest.mark.parametrize(
    ("A", "b", "message"),
    [
        # an explicitly stored zero: a row with one entry, 0 x_1 = 1
        (sp.csr_matrix(([0.0], [1], [0, 1]), shape=(1, 3)), [1.0], "an equality row is zero"),
        (sp.csr_matrix(np.array([[1.0, 0, 0], [2.0, 0, 0]])), [1.0, 1.0], "inconsistent held coordinates"),
        # the same row twice: S_EE = [[4, 4], [4, 4]] exactly (P = 4 I), its second pivot 0
        (sp.csr_matrix(np.full((2, 4), 2.0)), [1.0, 1.0], "dependent equality rows"),
    ],
)
def test_rejected_equality_rows_are_named(A: sp.csr_matrix, b: list[float], message: str) -> None:
    with pytest.raises(np.linalg.LinAlgError, match=f"^{message}$"):
        N = A.shape[1]
        SchurQP(4.0 * sp.identity(N, format="csr"), np.zeros(N), A, np.array(b))


def test_held_coordinates_agree_up_to_the_tolerance_inclusive() -> None:
    """Two rows holding x_0: values 0 and exactly ``qp_dual_atol`` agree (the bound is
    inclusive); three times that do not."""
    from larkit.tolerances import TOL

    A = sp.csr_matrix(np.array([[1.0, 0, 0], [1.0, 0, 0]]))
    qp = SchurQP(sp.identity(3, format="csr"), np.zeros(3), A, np.array([0.0, TOL.qp_dual_atol]))
    assert qp.free.tolist() == [1, 2]
    with pytest.raises(np.linalg.LinAlgError, match="inconsistent"):
        SchurQP(sp.identity(3, format="csr"), np.zeros(3), A, np.array([0.0, 3 * TOL.qp_dual_atol]))


def test_equality_check_is_relative_to_b_and_inclusive() -> None:
    """``equality_ok``: ``|A x - b| <= tol * max(1, |b|)``, evaluated by hand."""
    A = sp.csr_matrix(np.array([[1.0, 1.0, 0.0]]))
    big = SchurQP(sp.identity(3, format="csr"), np.zeros(3), A, np.array([1e4]))
    x = np.array([5e3, 5e3 + 1e-6, 0.0])  # residual 1e-6 <= 1e-9 * 1e4
    assert big.equality_ok(x, 1e-9) and not big.equality_ok(x, 1e-11)
    small = SchurQP(sp.identity(3, format="csr"), np.zeros(3), A, np.array([0.5]))
    assert not small.equality_ok(np.array([0.25, 0.25 + 1.5e-9, 0.0]), 1e-9)  # floor 1, not 2
    exact = SchurQP(sp.identity(3, format="csr"), np.zeros(3), A, np.array([0.0]))
    assert exact.equality_ok(np.array([0.0, 2.0**-30, 0.0]), 2.0**-30)  # equal to the bound
    none = SchurQP(sp.identity(3, format="csr"), np.zeros(3), sp.csr_matrix((0, 3)), np.zeros(0))
    assert none.equality_ok(np.full(3, np.nan), 1e-9)  # no rows: nothing to violate


def test_a_row_violated_by_exactly_tol_is_accepted() -> None:
    """min 1/2|x|^2 - x_0, x_0 <= 0.9: at the unconstrained optimum the row is violated by
    ``v = 1 - 0.9`` (in floating point); with ``tol = v`` it is accepted as it is."""
    G = sp.csr_matrix([[1.0, 0.0]])
    qp = SchurQP(sp.identity(2, format="csr"), np.array([-1.0, 0.0]), sp.csr_matrix((0, 2)), np.zeros(0))
    v = float((G @ qp.x0)[0] - 0.9)
    out = qp.solve(G, np.array([0.9]), tol=v)
    assert out is not None and out[2] == {}
    np.testing.assert_array_equal(out[0], [1.0, 0.0])


def test_row_keys_name_the_cached_columns() -> None:
    """Keys identify rows across calls: the second call passes the rows reversed with their
    keys reversed; cached columns and the warm start follow the keys (clarabel's answer),
    and the working set is reported under the given keys."""
    prob = random_qp(3, N=30, r=30, bounds=False)
    qp = SchurQP(prob.P, prob.q, prob.A, prob.b)
    keys = 100 + np.arange(30)
    first = qp.solve(prob.G[:15], prob.h[:15], keys=keys[:15])
    assert first is not None and first[2] and set(first[2]) <= set(keys[:15].tolist())
    rev = np.arange(30)[::-1]
    out = qp.solve(prob.G[rev], prob.h[rev], keys=keys[rev], warm=first[2])
    assert out is not None
    ref = solve_qp(prob, "clarabel")
    np.testing.assert_allclose(out[0], ref.x, atol=1e-6)
    assert set(out[2]) == {int(keys[rev][i]) for i in np.flatnonzero(out[1])}


def test_a_warm_start_at_the_optimum_certifies_in_one_pass() -> None:
    """Warm-started from its own optimal working set, the solve needs no new row: it
    returns the same optimum with ``max_iter=1``; cold, one pass is not enough."""
    prob = random_qp(2, N=30, r=30, bounds=False)
    qp = SchurQP(prob.P, prob.q, prob.A, prob.b)
    cold = qp.solve(prob.G, prob.h)
    assert cold is not None and len(cold[2]) >= 2
    assert SchurQP(prob.P, prob.q, prob.A, prob.b).solve(prob.G, prob.h, max_iter=1) is None
    warm = SchurQP(prob.P, prob.q, prob.A, prob.b).solve(prob.G, prob.h, warm=cold[2], max_iter=1)
    assert warm is not None
    np.testing.assert_allclose(warm[0], cold[0], atol=1e-9)
    assert set(warm[2]) == set(cold[2])


def test_a_zero_multiplier_in_the_warm_start_is_a_valid_optimum() -> None:
    """Every row inactive at the unconstrained optimum; a warm start holding one of them at
    multiplier 0 changes nothing: that optimum, certified, the row kept at 0."""
    G = sp.csr_matrix([[1.0, 0.0], [0.0, 1.0]])
    h = np.array([5.0, 5.0])
    qp = SchurQP(sp.identity(2, format="csr"), np.array([-1.0, -2.0]), sp.csr_matrix((0, 2)), np.zeros(0))
    out = qp.solve(G, h, warm={1: 0.0})
    assert out is not None
    np.testing.assert_allclose(out[0], [1.0, 2.0], atol=1e-15)
    assert out[2] == {1: 0.0} and np.all(out[1] == 0.0)


def test_a_row_leaves_the_working_set_when_its_multiplier_turns_negative() -> None:
    """min 1/2|x|^2 s.t. x_0 >= 1 (A) and x_0 + x_1/2 >= 2 (B, scaled by 1/4): A is the more
    violated at 0 and enters first; with B its multiplier would be -3, so it leaves; the
    optimum is B's projection of 0, (1.6, 0.8), multiplier 6.4 (by hand)."""
    G = sp.csr_matrix([[-1.0, 0.0], [-0.25, -0.125]])
    h = np.array([-1.0, -0.5])
    qp = SchurQP(sp.identity(2, format="csr"), np.zeros(2), sp.csr_matrix((0, 2)), np.zeros(0))
    out = qp.solve(G, h)
    assert out is not None
    np.testing.assert_allclose(out[0], [1.6, 0.8], atol=1e-12)
    np.testing.assert_allclose(out[1], [0.0, 6.4], atol=1e-12)
    assert out[2].keys() == {1}


def test_no_rows_give_an_empty_column_block() -> None:
    prob = random_qp(0, N=12, r=5)
    qp = SchurQP(prob.P, prob.q, prob.A, prob.b)
    Y = qp._columns(prob.G, np.zeros(0, dtype=int), np.zeros(0, dtype=int))
    assert Y.shape == (12, 0)


def test_spd_factor_kinds_and_failures(monkeypatch: pytest.MonkeyPatch) -> None:
    """``_SPDFactor``: dense up to DENSE_MAX inclusive (from a sparse matrix too), CHOLMOD
    above, SuperLU when cvxopt is missing; every kind solves like numpy; singular, tiny-
    pivot (relative to the largest) and indefinite matrices raise, each named."""
    import sys

    from larkit.qp.schur import DENSE_MAX, _SPDFactor

    rng = np.random.default_rng(7)
    small = sp.random(20, 20, density=0.2, random_state=1)
    S = (small.T @ small + sp.identity(20)).tocsr()
    b = rng.normal(size=20)
    f = _SPDFactor(S)
    assert f.kind == "dense" and f.n == 20
    np.testing.assert_allclose(f.solve(b), np.linalg.solve(S.toarray(), b), rtol=1e-10)
    assert _SPDFactor(sp.identity(DENSE_MAX, format="csr")).kind == "dense"
    big = sp.diags(np.linspace(1.0, 2.0, DENSE_MAX + 1), format="csr")
    assert _SPDFactor(big).kind == "cholmod"
    with pytest.raises(np.linalg.LinAlgError, match=r"^not positive definite \("):
        _SPDFactor(sp.diags(np.r_[np.ones(DENSE_MAX), -1.0], format="csr"))
    monkeypatch.setitem(sys.modules, "cvxopt", None)  # as if not installed: SuperLU
    lu = _SPDFactor(big)
    assert lu.kind == "splu"
    bb = rng.normal(size=DENSE_MAX + 1)
    np.testing.assert_allclose(lu.solve(bb), bb / big.diagonal(), rtol=1e-14)
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        _SPDFactor(sp.diags(np.r_[np.ones(DENSE_MAX), 0.0], format="csc"))
    # a pivot 1e-9 below a largest of 1e6: 1e-9 <= 1e-14 * 1e6, tiny relative to the largest
    with pytest.raises(np.linalg.LinAlgError, match=r"^not positive definite \(tiny pivot\)$"):
        _SPDFactor(sp.diags(np.r_[1e6 * np.ones(DENSE_MAX), 1e-9], format="csc"))
    ok = _SPDFactor(sp.diags(np.r_[1e6 * np.ones(DENSE_MAX), 1e-7], format="csc"))  # 1e-7 > 1e-8: kept
    assert ok.kind == "splu"


def test_the_cache_tracks_the_sparsity_pattern() -> None:
    """Three patterns of one shape (a band at offset 1, the same at offset 2: equal row
    counts, other columns; then offset 1 again): no reuse across patterns, every new
    pattern factorised and counted, and each answer that of a fresh solve."""
    N = 600

    def circulant(offset: int) -> sp.csr_matrix:
        i = np.arange(N)
        off = sp.csr_matrix((np.ones(2 * N), (np.r_[i, i], np.r_[(i + offset) % N, (i - offset) % N])), shape=(N, N))
        return (4.0 * sp.identity(N) + off).tocsr()

    rng = np.random.default_rng(3)
    q = rng.normal(size=N)
    A, b = sp.csr_matrix(rng.normal(size=(2, N))), rng.normal(size=2)
    cache = FactorCache()
    for k, offset in enumerate((1, 2, 1)):
        P = circulant(offset)
        qp = SchurQP(P, q, A, b, cache=cache)
        assert cache.stats["factorisations"] == k + 1 and cache.stats["reuses"] == 0
        np.testing.assert_allclose(qp.x0, kkt_x(P.toarray(), q, A.toarray(), b), atol=1e-10)


def test_no_cache_at_exactly_dense_max_free_variables() -> None:
    """The cache is for reduced Hessians above DENSE_MAX: at DENSE_MAX it stays empty."""
    N = schur_mod.DENSE_MAX
    cache = FactorCache()
    P = sp.diags(np.linspace(1.0, 2.0, N), format="csr")
    qp = SchurQP(P, np.ones(N), sp.csr_matrix((0, N)), np.zeros(0), cache=cache)
    assert qp._F.kind == "dense" and cache.factor is None and cache.key is None
    assert cache.stats == {"factorisations": 0, "reuses": 0, "cg_iterations": 0}
