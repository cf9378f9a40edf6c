"""Robot-static structure of the motion step, computed once per graph and cached.

The sparsity patterns of ``R(x)`` (eq. 5) and of the rate rows ``[R; -R]`` depend only
on the actuators, not on the configuration: building them through a COO matrix at every
step costs more than the step's arithmetic on small robots. :func:`static_for` returns a
small per-graph record (keyed by the edge array's bytes, a few graphs per process) from
which both matrices are assembled with one ``csr_matrix((data, indices, indptr))`` each.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from ..constraints._block import fast_csr
from ..kinematics import rigidity_matrix

__all__ = ["StepStatic", "static_for"]


@dataclass(frozen=True)
class StepStatic:
    """Index arrays of one graph (``m`` actuators, ``n`` vertices).

    Attributes
    ----------
    e0, e1 : ndarray (m,) int64
        The actuators' end vertices.
    order : ndarray (m, 6) int64
        Per row of R, the permutation of ``[u, -u]`` (columns of ``e0`` then ``e1``) into
        ascending column order.
    indices, indptr : ndarray
        CSR pattern of R (``6 m`` entries, sorted columns).
    rate_indices, rate_indptr : ndarray
        CSR pattern of ``[R; -R]``.
    """

    n: int
    m: int
    e0: np.ndarray
    e1: np.ndarray
    order: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    rate_indices: np.ndarray
    rate_indptr: np.ndarray

    def rigidity(self, positions: np.ndarray) -> sp.csr_matrix:
        """``R(x)`` (m, 3n), the same matrix as :func:`larkit.kinematics.rigidity_matrix`."""
        diff = positions[self.e0] - positions[self.e1]
        length = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        if not np.all(length > 0):
            return rigidity_matrix(positions, np.stack([self.e0, self.e1], axis=1))  # raises its InputError
        unit = diff / length[:, None]
        vals = np.concatenate([unit, -unit], axis=1)
        data = np.take_along_axis(vals, self.order, axis=1).ravel()
        return fast_csr(data, self.indices, self.indptr, (self.m, 3 * self.n))

    def rate_rows(self, R: sp.csr_matrix, n_extra: int) -> sp.csr_matrix:
        """``[R; -R]`` with ``n_extra`` empty columns appended (R from :meth:`rigidity`)."""
        return fast_csr(
            np.concatenate([R.data, -R.data]), self.rate_indices, self.rate_indptr, (2 * self.m, 3 * self.n + n_extra)
        )

    @cached_property
    def _gram_pattern(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(target, indices, indptr)``: CSR pattern of ``R^T R + eps I`` and, for each of
        its ``36 m + 3n`` terms (the 6x6 outer products of R's rows, then the diagonal), the
        position of its entry in the CSR data (computed on first use)."""
        m, N = self.m, 3 * self.n
        cols = self.indices.reshape(m, 6).astype(np.int64)
        r = np.concatenate([np.broadcast_to(cols[:, :, None], (m, 6, 6)).ravel(), np.arange(N)])
        c = np.concatenate([np.broadcast_to(cols[:, None, :], (m, 6, 6)).ravel(), np.arange(N)])
        keys, target = np.unique(r * N + c, return_inverse=True)
        itype = self.indices.dtype
        indices = (keys % N).astype(itype)
        indptr = np.searchsorted(keys // N, np.arange(N + 1)).astype(itype)
        return target.ravel(), indices, indptr

    def gram(self, R: sp.csr_matrix, eps: float) -> sp.csr_matrix:
        """``R^T R + eps I`` (3n, 3n) from the cached pattern (R from :meth:`rigidity`): each
        row of R is ``+-u`` in the columns of two vertices, so ``R^T R`` is a sum of 6x6
        outer products; the same matrix as a COO build with ``sum_duplicates`` up to the order
        of summation (round-off)."""
        target, indices, indptr = self._gram_pattern
        N = 3 * self.n
        vals = R.data.reshape(self.m, 6)
        terms = np.concatenate([(vals[:, :, None] * vals[:, None, :]).ravel(), np.full(N, float(eps))])
        data = np.bincount(target, weights=terms, minlength=indices.size)
        return fast_csr(data, indices, indptr, (N, N))

    def matches(self, R: sp.csr_matrix) -> bool:
        """Whether R has this graph's rigidity pattern (so :meth:`gram` applies)."""
        return (
            R.shape == (self.m, 3 * self.n)
            and R.indptr.size == self.indptr.size
            and R.indices.size == self.indices.size
            and (R.indptr is self.indptr or np.array_equal(R.indptr, self.indptr))
            and (R.indices is self.indices or np.array_equal(R.indices, self.indices))
        )


_CACHE: dict[tuple[int, bytes], StepStatic] = {}


def static_for(edges: np.ndarray, n_vertices: int) -> StepStatic:
    """The cached :class:`StepStatic` of a graph."""
    e = np.ascontiguousarray(edges, dtype=np.int64)
    key = (int(n_vertices), e.tobytes())
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    m = e.shape[0]
    cols = np.concatenate([3 * e[:, :1] + np.arange(3), 3 * e[:, 1:] + np.arange(3)], axis=1)
    order = np.argsort(cols, axis=1, kind="stable")
    # int32 index arrays when they fit (as scipy would choose): scipy then skips scanning them
    itype = np.int32 if 3 * n_vertices < 2**31 - 1 and 12 * m < 2**31 - 1 else np.int64
    indices = np.take_along_axis(cols, order, axis=1).ravel().astype(itype)
    indptr = np.arange(0, 6 * m + 1, 6, dtype=itype)
    rate_indices = np.concatenate([indices, indices])
    rate_indptr = np.concatenate([indptr, indptr[1:] + itype(6 * m)])
    st = StepStatic(n_vertices, m, e[:, 0].copy(), e[:, 1].copy(), order, indices, indptr, rate_indices, rate_indptr)
    if len(_CACHE) >= 8:  # a few robots per process
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = st
    return st
