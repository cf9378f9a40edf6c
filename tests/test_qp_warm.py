"""The own QP solver's warm start: an accepted answer satisfies the KKT conditions in full.

A warm start's multipliers are the first iterate as they are. When no row outside the working
set is violated, the old checks (multipliers >= 0, every row satisfied, A x = b) could accept
a point where a working-set row with a positive multiplier is not active: a stale working set
(another right-hand side, e.g. rate rows loosened under the same keys). The solver now also
checks complementarity and retries cold. Expected values come from clarabel, a cold solve, a
hand solution, or the KKT conditions evaluated here.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from larkit.qp import QPProblem, clarabel_backend
from larkit.qp.schur import SchurQP
from larkit.tolerances import TOL

KEY0 = 100  # row keys that are not row indices, so a call that drops them would show


def kkt_violations(
    P: sp.spmatrix, q: np.ndarray, A: sp.spmatrix, G: sp.spmatrix, h: np.ndarray, x: np.ndarray, z: np.ndarray
) -> dict[str, float]:
    """The KKT residuals of ``(x, z)`` for ``min 1/2 x'Px + q'x, A x = b, G x <= h``
    (A x = b is checked by the caller): stationarity with the least-squares equality
    multipliers, primal and dual infeasibility, and the worst slack of a row with z > 0."""
    g = P @ x + q + G.T @ z
    AT = A.T.toarray()
    if AT.shape[1]:
        g = g + AT @ np.linalg.lstsq(AT, -g, rcond=None)[0]
    slack = h - G @ x
    pos = z > 1e-9
    return {
        "stationarity": float(np.max(np.abs(g))),
        "primal": float(max(0.0, -np.min(slack, initial=0.0))),
        "dual": float(max(0.0, -np.min(z, initial=0.0))),
        "complementarity": float(np.max(np.abs(slack[pos]), initial=0.0)),
    }


def assert_kkt(P, q, A, b, G, h, x, z, tol: float = 1e-7) -> None:
    v = kkt_violations(P, q, A, G, h, x, z)
    assert all(val <= tol for val in v.values()), v
    if A.shape[0]:
        assert np.max(np.abs(A @ x - b)) <= tol


def test_stale_multiplier_of_an_inactive_row_is_not_accepted() -> None:
    """min 1/2|x|^2 - x_0 - 2 x_1 s.t. x <= 5: the unconstrained optimum (1, 2) is inside.
    A warm start holding row 1 at multiplier 5 gives x = (1, -3), feasible with lam >= 0,
    but row 1 is not active: the answer must be (1, 2) with no active row (by hand)."""
    P = sp.identity(2, format="csr")
    q = np.array([-1.0, -2.0])
    A, b = sp.csr_matrix((0, 2)), np.zeros(0)
    G, h = sp.identity(2, format="csr"), np.array([5.0, 5.0])
    out = SchurQP(P, q, A, b).solve(G, h, warm={1: 5.0})
    assert out is not None
    x, z, work = out
    np.testing.assert_allclose(x, [1.0, 2.0], atol=1e-12)
    np.testing.assert_array_equal(z, [0.0, 0.0])
    assert work == {}
    assert_kkt(P, q, A, b, G, h, x, z, tol=1e-12)


def random_problem(seed: int, N: int = 24, p: int = 2, r: int = 30):
    """A strictly convex QP with equality rows, ``G x <= h`` feasible at ``x_feas`` with
    margins ``m`` (h = G x_feas + m), and a linear term pushing the optimum against rows."""
    rng = np.random.default_rng(seed)
    R = sp.random(2 * N, N, density=0.2, random_state=seed)
    P = (R.T @ R + 1e-1 * sp.identity(N)).tocsr()
    x_feas = rng.normal(size=N) * 0.3
    A = sp.csr_matrix(rng.normal(size=(p, N)))
    G = sp.csr_matrix(rng.normal(size=(r, N)))
    m = rng.random(r) * 0.3
    return rng, P, rng.normal(size=N) * 4, A, A @ x_feas, G, x_feas, m


def stale_case(seed: int, how: str):
    """A QP, a working set optimal for its first right-hand side, and a second (G, h, keys)
    for which that working set is stale: active rows loosened, rows tightened, or rows
    removed (the working set's first rows among them)."""
    rng, P, q, A, b, G, x_feas, m = random_problem(seed)
    r = G.shape[0]
    keys = KEY0 + np.arange(r)
    h = G @ x_feas + m
    first = SchurQP(P, q, A, b).solve(G, h, keys=keys)
    assert first is not None and len(first[2]) >= 2
    active = np.array(sorted(first[2])) - KEY0
    if how == "loosened":  # every active row far from its bound: the old multipliers hold none
        h2 = h.copy()
        h2[active] += 10.0
        return P, q, A, b, G, h2, keys, first[2]
    if how == "tightened":  # margins shrunk (still feasible at x_feas): more rows bind
        return P, q, A, b, G, G @ x_feas + m * rng.random(r) * 0.5, keys, first[2]
    keep = np.setdiff1d(np.arange(r), active[: max(1, active.size // 2)])
    return P, q, A, b, sp.csr_matrix(G[keep]), h[keep], keys[keep], first[2]


@pytest.fixture
def solve_calls(monkeypatch: pytest.MonkeyPatch) -> list[bool]:
    """Records every ``SchurQP.solve`` call (True when warm), the cold retry included."""
    calls: list[bool] = []
    orig = SchurQP.solve

    def counting(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        calls.append(bool(kwargs.get("warm")))
        return orig(self, *args, **kwargs)

    monkeypatch.setattr(SchurQP, "solve", counting)
    return calls


@pytest.mark.parametrize("how", ["loosened", "tightened", "removed"])
@pytest.mark.parametrize("seed", range(5))
def test_a_stale_warm_start_gives_the_cold_optimum(seed: int, how: str, solve_calls: list[bool]) -> None:
    """Warm from a stale working set: clarabel's optimum, the cold solve's x and working
    set, the KKT conditions in full, and multipliers reported under the given keys."""
    P, q, A, b, G, h, keys, warm = stale_case(seed, how)
    # clarabel at tol 1e-12: at its default 1e-9 an interior point stops 1.3e-5 from the
    # optimum on seed 1 (a row at multiplier 9e-5, nearly degenerate); at 1e-12 within 2e-8.
    ref = clarabel_backend.solve(QPProblem(P, q, A, b, G, h), tol=1e-12)
    assert ref.ok
    cold = SchurQP(P, q, A, b).solve(G, h, keys=keys)
    solve_calls.clear()
    out = SchurQP(P, q, A, b).solve(G, h, keys=keys, warm=warm)
    assert out is not None and cold is not None
    x, z, work = out
    np.testing.assert_allclose(x, ref.x, atol=1e-6)
    np.testing.assert_allclose(x, cold[0], atol=1e-9)
    assert_kkt(P, q, A, b, G, h, x, z)
    assert set(work) == {int(keys[i]) for i in np.flatnonzero(z)}
    assert all(z[np.flatnonzero(keys == k)[0]] == v for k, v in work.items())
    if how == "loosened":  # nothing is violated: only complementarity rejects the warm start
        assert solve_calls == [True, False]


def test_fresh_warm_start_is_accepted_without_the_cold_retry(solve_calls: list[bool]) -> None:
    """The previous solve's own working set, the same h: accepted on the fast path (one
    call, no retry), the same optimum."""
    for seed in range(5):
        _, P, q, A, b, G, x_feas, m = random_problem(seed)
        h = G @ x_feas + m
        keys = KEY0 + np.arange(G.shape[0])
        qp = SchurQP(P, q, A, b)
        cold = qp.solve(G, h, keys=keys)
        assert cold is not None and cold[2]
        solve_calls.clear()
        out = qp.solve(G, h, keys=keys, warm=cold[2], max_iter=1)
        assert solve_calls == [True]
        assert out is not None
        np.testing.assert_allclose(out[0], cold[0], atol=1e-9)
        assert out[2].keys() == cold[2].keys()


def test_the_cold_retry_keeps_the_call_options() -> None:
    """The retry is the cold solve of the same call, with its tol and iteration cap. With
    h = (5, 1.5) the unconstrained optimum (1, 2) violates row 1 by 0.5: at tol 0.6 it is
    the answer; the stale warm start {1: 5} (x = (1, -3), row 1 slack 4.5 > tol) is
    retried at tol 0.6, not at the default. One pass cannot certify the problem cold at the
    default tol (row 1 must enter), so with max_iter=1 neither can the retry (by hand)."""
    P = sp.identity(2, format="csr")
    q = np.array([-1.0, -2.0])
    A, b = sp.csr_matrix((0, 2)), np.zeros(0)
    G, h = sp.identity(2, format="csr"), np.array([5.0, 1.5])
    keys = np.array([KEY0, KEY0 + 1])
    warm = {KEY0 + 1: 5.0}
    out = SchurQP(P, q, A, b).solve(G, h, keys=keys, warm=warm, tol=0.6)
    assert out is not None
    np.testing.assert_allclose(out[0], [1.0, 2.0], atol=1e-12)
    assert out[2] == {}
    assert SchurQP(P, q, A, b).solve(G, h, keys=keys, warm=warm, max_iter=1) is None
    full = SchurQP(P, q, A, b).solve(G, h, keys=keys, warm=warm)
    assert full is not None
    np.testing.assert_allclose(full[0], [1.0, 1.5], atol=1e-12)
    assert full[2].keys() == {KEY0 + 1}


def test_complementarity_bounds_are_inclusive(solve_calls: list[bool]) -> None:
    """The complementarity check's two bounds, like the primal one, accept equality: a
    multiplier of exactly qp_dual_atol (1e-12) counts as zero, and a row with a positive
    multiplier at slack exactly tol counts as active. Both warm starts are accepted on the
    fast path (one call), with their working set (by hand: x = (1, 2) - (0, w))."""
    P = sp.identity(2, format="csr")
    q = np.array([-1.0, -2.0])
    A, b = sp.csr_matrix((0, 2)), np.zeros(0)
    G = sp.identity(2, format="csr")
    out = SchurQP(P, q, A, b).solve(G, np.array([5.0, 5.0]), warm={1: TOL.qp_dual_atol})
    assert solve_calls == [True] and out is not None
    assert out[2] == {1: TOL.qp_dual_atol}
    solve_calls.clear()
    # w = 0.5: x_1 = 1.5, h_1 = 1.75, slack 0.25 = tol exactly (all binary fractions)
    out = SchurQP(P, q, A, b).solve(G, np.array([5.0, 1.75]), warm={1: 0.5}, tol=0.25)
    assert solve_calls == [True] and out is not None
    np.testing.assert_array_equal(out[0], [1.0, 1.5])
    assert out[2] == {1: 0.5}
