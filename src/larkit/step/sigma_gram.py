r"""The sound guard's singular values, cheaply: one Gram matrix per configuration, cached (issue 21).

The guard needs, at a configuration, the few smallest singular triplets of two matrices:
``H = [R; C]`` (R the rigidity matrix, eq. 5; C the held contact rows) and R itself (its
(3n-6)-th and those just above it). Both are tall with ``N = 3n`` columns, so their
singular values are the square roots of the eigenvalues of their Gram matrices, and

.. math::

    H^T H = R^T R + C^T C ,

one product ``R^T R`` (C's rows hold one coordinate each: ``C^T C`` is diagonal) serves both.
A symmetric eigen-solve of the ``N x N`` Gram matrix for a few of its smallest eigenpairs
(LAPACK ``syevr``) costs about a third of a dense SVD, and ``u = A v / sigma``.

The eigenvalues of the Gram matrix carry an absolute error ``~ eps ||A||^2``, so sigma is
accurate to ``~ eps ||A||^2 / (2 sigma)``: far better than needed near the floor (2e-3),
but not near zero, where :data:`TOL.sigma_gram_min` hands over to the dense SVD.

Results are cached by configuration (positions, edges, the held coordinates, the cluster
cap), so the controller's landing check and the next step's start, which ask for the same
frame, share one solve.

:func:`weyl_bound` is the cheap proof that lets the step skip the exact check at a trial
point: singular values move by at most ``||A' - A||_2`` (Weyl), and for a sparse ``dR``
``||dR||_2 <= min(||dR||_F, sqrt(||dR||_1 ||dR||_inf))``.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from ..tolerances import TOL

__all__ = ["Triplet", "clear_cache", "low_triplets_both", "spectral_norm_bound", "svd_triplets", "weyl_bound"]

#: A singular triplet ``(sigma, u, v)``.
Triplet = tuple[float, np.ndarray, np.ndarray]

#: Eigenpairs asked of LAPACK at once; more only when all of them are inside the cluster cap.
BATCH = 6
#: Configurations kept (the landing, the next start, a trial point or two).
CACHE_SIZE = 16

_cache: OrderedDict[bytes, tuple[list[Triplet], list[Triplet]]] = OrderedDict()


def clear_cache() -> None:
    """Forget every cached configuration (tests; a changed robot never hits: edges are in the key)."""
    _cache.clear()


def _held_diagonal(held: sp.csr_matrix, N: int) -> np.ndarray | None:
    """``diag(C^T C)`` ``(N,)`` when every held row holds one coordinate (else None)."""
    if held.shape[0] == 0:
        return np.zeros(N)
    if np.any(np.diff(held.indptr) != 1):
        return None
    return np.bincount(held.indices, weights=np.asarray(held.data, dtype=np.float64) ** 2, minlength=N)


def svd_triplets(A: np.ndarray, k_last: int, cap: float) -> list[Triplet]:
    """The dense-SVD reference: triplets with descending index <= ``k_last`` and ``s < cap``,
    smallest first; always the ``k_last``-th."""
    U, s, Vt = scipy.linalg.svd(A, full_matrices=False)
    idx = [i for i in range(k_last, -1, -1) if s[i] < cap or i == k_last]
    return [(float(s[i]), U[:, i], Vt[i]) for i in idx]


def _gram_triplets(A: np.ndarray, G: np.ndarray, k_last: int, cap: float) -> list[Triplet]:
    """As :func:`svd_triplets`, from the Gram matrix ``G = A^T A`` ``(N, N)``.

    The ``k_last``-th singular value (descending, from 0) is the ``N-1-k_last``-th smallest
    eigenvalue of G. Falls back to the SVD when it is below ``TOL.sigma_gram_min``.
    """
    N = G.shape[0]
    j0 = N - 1 - k_last
    hi = j0  # the smallest alone first (half the cost of a batch): more only when it is inside the cap
    while True:
        w, V = scipy.linalg.eigh(G, subset_by_index=[j0, hi], driver="evr", check_finite=False)
        if hi == N - 1 or w[-1] >= cap * cap:
            break
        hi = min(N - 1, j0 + max(BATCH, 2 * (hi - j0 + 1)) - 1)  # all inside the cap: ask for more
    if w[0] < TOL.sigma_gram_min**2:
        return svd_triplets(A, k_last, cap)
    out: list[Triplet] = []
    for r in range(w.size):
        s = float(np.sqrt(w[r]))
        if r > 0 and s >= cap:
            break
        v = V[:, r]
        out.append((s, (A @ v) / s, v))
    return out


def low_triplets_both(
    positions: np.ndarray, edges: np.ndarray, R: sp.csr_matrix, held: sp.csr_matrix, cap: float
) -> tuple[list[Triplet], list[Triplet]]:
    """The low singular triplets of ``H = [R; held]`` and of R: ``(pairs_H, pairs_R)``.

    Parameters
    ----------
    positions : ndarray (n, 3), metres
        The configuration R was built at (the cache key, with ``edges``).
    edges : ndarray (m, 2) int
    R : scipy.sparse.csr_matrix (m, 3n)
        Rigidity matrix at ``positions`` (eq. 5), unit rows.
    held : scipy.sparse.csr_matrix (c, 3n)
        The held rows (contacts).
    cap : float
        Every singular value below ``cap`` is returned, smallest first; always the smallest
        of H and the (3n-6)-th of R (index ``N-1`` and ``N-7`` descending).

    Returns
    -------
    pairs_H, pairs_R : list of (sigma, u, v)
        ``u`` has H's (resp. R's) rows, ``v`` is ``(3n,)``. Dense regime only: ``3n <=
        DENSE_SVD_MAX`` with at least ``3n`` rows in H and ``3n-6`` in R (the caller checks).
    """
    N = R.shape[1]
    d = _held_diagonal(held, N)
    key = b"".join(
        [
            np.ascontiguousarray(positions, dtype=np.float64).tobytes(),
            np.ascontiguousarray(edges, dtype=np.int64).tobytes(),
            (d if d is not None else (held.T @ held).toarray()).tobytes(),
            np.float64(cap).tobytes(),
        ]
    )
    hit = _cache.get(key)
    if hit is not None:
        _cache.move_to_end(key)
        return hit
    Rd = R.toarray()
    G_R = Rd.T @ Rd
    if d is not None:
        G_H = G_R.copy()
        G_H[np.diag_indices(N)] += d
    else:
        G_H = G_R + (held.T @ held).toarray()
    Hd = np.vstack([Rd, held.toarray()]) if held.shape[0] else Rd  # (for u = H v / sigma)
    res = (_gram_triplets(Hd, G_H, N - 1, cap), _gram_triplets(Rd, G_R, N - 7, cap))
    _cache[key] = res
    if len(_cache) > CACHE_SIZE:
        _cache.popitem(last=False)
    return res


def spectral_norm_bound(D: sp.spmatrix) -> float:
    """An upper bound of ``||D||_2``: ``min(||D||_F, sqrt(||D||_1 ||D||_inf))`` (no factorisation)."""
    D = sp.csr_matrix(D)
    return _norm_bound(np.asarray(D.data, dtype=np.float64), D.indices, D.indptr, D.shape[1])


def _norm_bound(data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, cols: int) -> float:
    """:func:`spectral_norm_bound` of the CSR matrix ``(data, indices, indptr)``."""
    if data.size == 0:
        return 0.0
    a = np.abs(data)
    fro = float(np.sqrt(a @ a))
    one = float(np.bincount(indices, weights=a, minlength=cols).max())
    rows = np.repeat(np.arange(indptr.size - 1), np.diff(indptr))
    inf = float(np.bincount(rows, weights=a).max())
    return min(fro, float(np.sqrt(one * inf)))


def weyl_bound(R0: sp.csr_matrix, R1: sp.csr_matrix) -> float:
    """How far any singular value of R (and of ``[R; C]`` with the same C) can move from R0 to R1.

    Weyl's inequality: ``|sigma_i(A + D) - sigma_i(A)| <= ||D||_2``; this returns
    :func:`spectral_norm_bound` of ``D = R1 - R0`` plus ``TOL.sigma_weyl_atol`` (the
    round-off of the computed sigmas), so ``sigma(R0) -
    weyl_bound(R0, R1)`` is a proven lower bound of ``sigma(R1)``.
    """
    if R0.shape == R1.shape and np.array_equal(R0.indptr, R1.indptr) and np.array_equal(R0.indices, R1.indices):
        # the same pattern (the step's cached one): the difference is the difference of the data
        b = _norm_bound(R1.data - R0.data, R0.indices, R0.indptr, R0.shape[1])
    else:
        b = spectral_norm_bound(R1 - R0)
    return b + TOL.sigma_weyl_atol
