"""The fast CSR path's self-test compares the two constructions on a valid matrix only.

``_block._fast_path_works`` builds a sample matrix both ways and compares products of
them. Its sample must be a valid CSR pattern: scipy's constructor checks only the array
shapes, and an index out of range or a decreasing ``indptr`` makes ``toarray`` and the
products read and write outside the arrays (undefined behaviour at import, a crash at
worst). Here every ``csr_matrix`` the self-test builds gets scipy's full format check.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from larkit.constraints import _block as block


def test_the_self_test_passes_with_scipys_full_format_check_on(monkeypatch: pytest.MonkeyPatch) -> None:
    checked = []
    scipys_check = sp.csr_matrix.check_format

    def check_everything(self: sp.csr_matrix, full_check: bool = False) -> None:
        scipys_check(self, full_check=True)  # bounds of indices, indptr non-decreasing from 0
        checked.append(self.shape)

    monkeypatch.setattr(sp.csr_matrix, "check_format", check_everything)
    # the check is live: an out-of-range column is refused by the constructor now
    with pytest.raises(ValueError):
        sp.csr_matrix((np.ones(1), np.array([4]), np.array([0, 1])), shape=(1, 4))
    checked.clear()
    assert block._fast_path_works() is True
    assert (3, 4) in checked  # the self-test's reference matrix went through the check
