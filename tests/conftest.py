"""Shared fixtures: the catalogue of reference robots used across the test suite."""

from __future__ import annotations

import numpy as np
import pytest

from larkit.model import ActuatorLimits, Robot
from larkit.robots import get_robot

CATALOGUE = [
    "tetrahedron",
    "octahedron",
    "braced-cube",
    "fig2-nonrigid",
    "fig2-minimal",
    "fig2-degenerate",
    "fig2-overbraced",
    "pyramid34",
    "octet-2x1x1",
]


@pytest.fixture(params=CATALOGUE)
def catalogue_robot(request: pytest.FixtureRequest) -> Robot:
    return get_robot(request.param)


def random_framework(rng: np.random.Generator, n: int, density: float = 0.6) -> Robot:
    """A connected random framework: a spanning path plus random extra edges."""
    pos = rng.normal(size=(n, 3))
    perm = rng.permutation(n)
    edges = {tuple(sorted((int(perm[i]), int(perm[i + 1])))) for i in range(n - 1)}
    for i in range(n):
        for j in range(i + 1, n):
            if rng.random() < density:
                edges.add((i, j))
    limits = ActuatorLimits(min_length=0.0, max_length=100.0, diameter=0.0)
    return Robot("random", pos, np.array(sorted(edges)), limits)
