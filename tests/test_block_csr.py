"""The unchecked CSR construction of the constraint blocks (issue 22, ``_block.py``): its
index dtype follows scipy's own rule for the declared shape, and when the fast path is
off the checked constructor builds the matrix with the declared shape."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse._sputils import get_index_dtype

import larkit.constraints._block as block

DATA = np.array([1.0, -2.0, 3.0, 0.5, 4.0])
INDICES = np.array([0, 3, 1, 2, 3])
INDPTR = np.array([0, 2, 2, 5])


@pytest.mark.parametrize("shape", [(3, 4), (3, 2**31 + 5), (2**31 + 5, 4), (3, 2**40)])
def test_index_dtype_is_scipys_for_the_declared_shape(shape: tuple[int, int]) -> None:
    """A dimension beyond int32 needs int64 indices (scipy's get_index_dtype of the largest
    of the shape and the number of entries); small ones take int32, as scipy would."""
    out = block._unchecked_csr(DATA, INDICES, INDPTR, shape)
    want = get_index_dtype(maxval=max(*shape, INDICES.size))
    assert out.indices.dtype == want and out.indptr.dtype == want
    assert out.shape == shape


def test_without_the_fast_path_the_checked_constructor_builds_the_declared_shape(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With the fast path off (a scipy whose private layout it does not match), fast_csr
    never calls the unchecked construction, and keeps trailing empty columns (shape
    (3, 6) where the largest column index is 3)."""

    def unchecked(*args: object) -> None:
        raise AssertionError("the unchecked construction was used with the fast path off")

    monkeypatch.setattr(block, "_FAST_OK", False)
    monkeypatch.setattr(block, "_unchecked_csr", unchecked)
    got = block.fast_csr(DATA, INDICES, INDPTR, (3, 6))
    ref = sp.csr_matrix((DATA, INDICES, INDPTR), shape=(3, 6))
    assert got.shape == (3, 6)
    assert np.array_equal(got.toarray(), ref.toarray())
