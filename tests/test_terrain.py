"""Terrain height fields: values, gradients against finite differences, spec round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest

from larkit.errors import InputError
from larkit.terrain import FlatGround, Slope, Step, Terrain, terrain_from_spec

TERRAINS = [
    FlatGround(),
    FlatGround(0.3),
    Slope((0.2, -0.1), 0.05),
    Slope.from_angle(0.3, (1.0, 1.0)),
    Step(0.1, 1.0),
    Step(-0.2, 0.5, (0.6, 0.8), ramp=0.05, z0=0.1),
]


@pytest.mark.parametrize("terrain", TERRAINS, ids=lambda t: type(t).__name__)
def test_gradient_matches_finite_differences(terrain: Terrain) -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform(-1, 2, size=(200, 2))
    if isinstance(terrain, Step):  # also sample densely on the ramp
        d = np.asarray(terrain.direction)
        u = terrain.position + rng.uniform(-0.6, 0.6, 200) * terrain.ramp
        xy = np.concatenate([xy, u[:, None] * d + rng.normal(size=(200, 1)) * np.array([-d[1], d[0]])])
    h = 1e-7
    fd = np.stack([(terrain.height(xy + h * e) - terrain.height(xy - h * e)) / (2 * h) for e in np.eye(2)], axis=1)
    np.testing.assert_allclose(terrain.gradient(xy), fd, atol=1e-5 * max(1.0, terrain.lipschitz))
    assert np.all(np.linalg.norm(terrain.gradient(xy), axis=1) <= terrain.lipschitz + 1e-12)


@pytest.mark.parametrize("terrain", TERRAINS, ids=lambda t: type(t).__name__)
def test_spec_round_trip(terrain: Terrain) -> None:
    spec = json.loads(json.dumps(terrain.to_spec()))
    again = terrain_from_spec(spec)
    assert again == terrain
    assert terrain_from_spec(json.dumps(spec)) == terrain


def test_known_values() -> None:
    xy = np.array([[0.0, 0.0], [2.0, 1.0]])
    np.testing.assert_allclose(Slope((0.5, 0.25), 1.0).height(xy), [1.0, 2.25])
    step = Step(0.1, 1.0, ramp=0.02)
    np.testing.assert_allclose(
        step.height(np.array([[0.98, 0], [0.99, 0], [1.0, 5], [1.01, 0], [3, 0]])), [0, 0, 0.05, 0.1, 0.1]
    )
    np.testing.assert_allclose(Slope.from_angle(np.pi / 4, (0.0, 2.0)).gradient_xy, (0.0, 1.0), atol=1e-15)
    assert step.height(np.array([1.0, 0.0])).shape == (1,)


@pytest.mark.parametrize(
    "spec",
    [
        {"type": "bumpy"},
        {"z0": 0},
        {"type": "flat", "z0": "high"},
        {"type": "slope", "gradient": [1]},
        {"type": "slope", "angle": 2.0},
        {"type": "step", "ramp": 0},
        {"type": "step", "height": float("nan")},
        {"type": "step", "direction": [0, 0]},
        "not json",
        [1, 2],
    ],
)
def test_bad_spec(spec: object) -> None:
    with pytest.raises(InputError, match="terrain"):
        terrain_from_spec(spec)
