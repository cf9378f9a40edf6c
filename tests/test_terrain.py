"""Terrain height fields: values, gradients against finite differences, spec round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest

from larkit.errors import InputError
from larkit.terrain import FlatGround, Heightmap, Slope, Step, Terrain, terrain_from_spec

TERRAINS = [
    FlatGround(),
    FlatGround(0.3),
    Slope((0.2, -0.1), 0.05),
    Slope.from_angle(0.3, (1.0, 1.0)),
    Step(0.1, 1.0),
    Step(-0.2, 0.5, (0.6, 0.8), ramp=0.05, z0=0.1),
    Heightmap(np.random.default_rng(3).uniform(0, 0.2, (7, 9)), 0.37, (-0.5, -0.8), 1.5),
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
        {"type": "heightmap", "resolution": 0.1},
        {"type": "heightmap", "heights": [[0, 1]], "resolution": 0.1},
        {"type": "heightmap", "heights": [[0, 1], [0, "x"]], "resolution": 0.1},
        {"type": "heightmap", "heights": [[0, 1], [0, 1]], "resolution": -1},
        "not json",
        [1, 2],
    ],
)
def test_bad_spec(spec: object) -> None:
    with pytest.raises(InputError, match="terrain"):
        terrain_from_spec(spec)


def test_heightmap_bilinear_known_values() -> None:
    # z = 2 x + 3 y + x y is reproduced exactly by bilinear interpolation on any grid
    xs, ys = np.arange(4) * 0.5 + 1.0, np.arange(3) * 0.5 - 1.0
    X, Y = np.meshgrid(xs, ys)
    hm = Heightmap(2 * X + 3 * Y + X * Y, 0.5, (1.0, -1.0), 1.0)
    rng = np.random.default_rng(1)
    p = np.stack([rng.uniform(1.0, 2.5, 100), rng.uniform(-1.0, 0.0, 100)], axis=1)
    np.testing.assert_allclose(hm.height(p), 2 * p[:, 0] + 3 * p[:, 1] + p[:, 0] * p[:, 1], atol=1e-12)
    np.testing.assert_allclose(hm.gradient(p), np.stack([2 + p[:, 1], 3 + p[:, 0]], axis=1), atol=1e-12)
    # beyond the border: the border's height, no gradient across it
    far = np.array([[10.0, -0.5]])
    np.testing.assert_allclose(hm.height(far), 2 * 2.5 + 3 * -0.5 + 2.5 * -0.5)
    assert hm.gradient(far)[0, 0] == 0.0


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        # a scene's slope (degrees) read by the trajectory reader was flat ground before
        ({"type": "slope", "degrees": 5.7, "direction_deg": 0}, "unknown field(s) 'degrees', 'direction_deg'"),
        ({"type": "flat", "z0": 0, "height": 1.0}, "unknown field(s) 'height' for type 'flat'"),
        ({"type": "step", "height": 0.1, "angle": 1.0}, "unknown field(s) 'angle' for type 'step'"),
        ({"type": "slope"}, "either 'gradient' [gx, gy] or 'angle' (rad), not both or neither"),
        ({"type": "slope", "gradient": [0.1, 0], "angle": 0.1}, "not both or neither"),
        ({"type": "slope", "gradient": [0.1, 0], "direction": [1, 0]}, "'direction' goes with 'angle'"),
    ],
)
def test_spec_fields_are_checked_not_dropped(spec: dict[str, object], words: str) -> None:
    with pytest.raises(InputError) as err:
        terrain_from_spec(spec)
    assert words in str(err.value)


def test_every_terrain_spec_round_trips_through_the_strict_reader() -> None:
    for terrain in (FlatGround(0.2), Slope((0.1, -0.05), 0.3), Step(0.1, 1.0, (0.0, 1.0), 0.02, 0.1)):
        assert terrain_from_spec(terrain.to_spec()) == terrain
    slope = terrain_from_spec({"type": "slope", "angle": 0.1, "direction": [0, 1]})
    assert slope == Slope.from_angle(0.1, (0.0, 1.0), 0.0)
