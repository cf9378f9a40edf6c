"""The broad phase's round-off slack covers float64 only, so positions given in float32
are taken as float64 at entry, on the numpy path and the kernels' alike: the candidates
are the float64 ones, a superset of the pairs closer than the threshold (issue 22: the
kernel's own cast, mutated away by candidate_pairs mutants 152 and 154, is now moot)."""

from __future__ import annotations

import numpy as np
import pytest

from larkit import kernels
from larkit.constraints.broadphase import candidate_pairs
from larkit.constraints.segments import segment_distance


@pytest.mark.parametrize("jit", [False, True])  # numba is a dependency: both paths always run
@pytest.mark.parametrize("method", ["all", "tree", "verlet"])
@pytest.mark.parametrize("seed", range(3))
def test_float32_positions_give_the_float64_candidates(method: str, seed: int, jit: bool) -> None:
    rng = np.random.default_rng(seed)
    n, m = 40, 90
    p32 = (1e3 + rng.uniform(0, 3, size=(n, 3))).astype(np.float32)  # far from the origin: float32 ulps ~6e-5 m
    p64 = p32.astype(np.float64)
    edges = np.unique(np.sort(rng.integers(0, n, size=(m, 2)), axis=1), axis=0)
    edges = edges[edges[:, 0] != edges[:, 1]]
    threshold = 0.3
    with kernels.use_jit(jit):
        got = candidate_pairs(p32, edges, threshold, method=method)
        assert np.array_equal(got, candidate_pairs(p64, edges, threshold, method=method))
    a, b = np.triu_indices(len(edges), 1)
    disjoint = ~(
        (edges[a, 0] == edges[b, 0])
        | (edges[a, 0] == edges[b, 1])
        | (edges[a, 1] == edges[b, 0])
        | (edges[a, 1] == edges[b, 1])
    )
    a, b = a[disjoint], b[disjoint]
    d = segment_distance(p64[edges[a, 0]], p64[edges[a, 1]], p64[edges[b, 0]], p64[edges[b, 1]]).distance
    close = {(int(i), int(j)) for i, j in zip(a[d < threshold], b[d < threshold], strict=True)}
    assert close <= {tuple(map(int, r)) for r in got}
