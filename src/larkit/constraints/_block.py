"""A block of constraints of one kind with a fixed number of Jacobian entries per row."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["Block", "fast_csr", "vertex_cols"]

_INT32_MAX = 2**31 - 1
_TEMPLATE = sp.csr_matrix((1, 1))  # attributes every csr_matrix carries (maxprint, ...)


def fast_csr(data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, shape: tuple[int, int]) -> sp.csr_matrix:
    """``csr_matrix((data, indices, indptr), shape=shape)`` without scipy's checks.

    scipy's constructor scans the index arrays to choose their dtype and checks the format
    (~20 us a call, several calls per motion step on small robots). The caller guarantees a
    valid pattern: ``indptr`` (rows + 1,) non-decreasing from 0 to ``indices.size``,
    ``indices`` in ``[0, shape[1])``. The index arrays are cast to the dtype scipy would
    choose (int32 when it fits) and not copied otherwise; the matrix equals the
    constructor's (tested).
    """
    if not _FAST_OK:
        return sp.csr_matrix((data, indices, indptr), shape=shape)
    return _unchecked_csr(data, indices, indptr, shape)


def _unchecked_csr(data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, shape: tuple[int, int]) -> sp.csr_matrix:
    M, N = int(shape[0]), int(shape[1])
    itype = np.int32 if max(M, N, int(indices.size)) < _INT32_MAX else np.int64
    out = object.__new__(sp.csr_matrix)
    out.__dict__.update(_TEMPLATE.__dict__)
    out._shape = (M, N)
    out.indices = np.asarray(indices).astype(itype, copy=False)
    out.indptr = np.asarray(indptr).astype(itype, copy=False)
    out.data = np.asarray(data, dtype=np.float64)
    return out


def _fast_path_works() -> bool:
    """Whether the unchecked construction (which relies on scipy's private layout) gives
    the constructor's matrix under the installed scipy; if not, the checked one is used."""
    rng = np.random.default_rng(0)
    indptr = np.array([0, 2, 2, 5])
    indices = np.array([0, 3, 1, 2, 3])
    data = rng.normal(size=5)
    try:
        fast = _unchecked_csr(data, indices, indptr, (3, 4))
        ref = sp.csr_matrix((data, indices, indptr), shape=(3, 4))
        x = rng.normal(size=4)
        return bool(
            fast.shape == ref.shape
            and np.array_equal(fast.toarray(), ref.toarray())
            and np.array_equal(fast @ x, ref @ x)
            and np.array_equal((fast.T @ fast).toarray(), (ref.T @ ref).toarray())
            and np.array_equal(sp.vstack([fast, ref]).toarray(), sp.vstack([ref, ref]).toarray())
        )
    except Exception:  # any change in scipy's internals: fall back, never fail
        return False


_FAST_OK = _fast_path_works()


@dataclass(frozen=True)
class Block:
    """Constraints of one kind: values, members and a row-wise sparse Jacobian.

    Attributes
    ----------
    values : ndarray (k,)
    members : ndarray (k, 3) int64
    cols : ndarray (k, c) int64
        Columns (indices into the vertex-major state) of row ``i``'s nonzeros.
    vals : ndarray (k, c)
        The Jacobian entries; repeated columns in a row add up.
    """

    values: np.ndarray
    members: np.ndarray
    cols: np.ndarray
    vals: np.ndarray

    def take(self, keep: np.ndarray) -> Block:
        return Block(self.values[keep], self.members[keep], self.cols[keep], self.vals[keep])


def vertex_cols(vertices: np.ndarray) -> np.ndarray:
    """Columns ``(k, 3 * v)`` of the x, y, z coordinates of each row's vertices ``(k, v)``."""
    v = np.asarray(vertices, dtype=np.int64)
    return (3 * v[:, :, None] + np.arange(3)).reshape(v.shape[0], 3 * v.shape[1])
