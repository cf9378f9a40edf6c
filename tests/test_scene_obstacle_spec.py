"""An obstacle's ``to_spec`` reads back through the scene reader as the same obstacle."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from larkit.constraints.obstacles import Box, Cylinder
from larkit.scene import SceneError, scene_from_spec

SLOPE = {"type": "slope", "degrees": 8.0, "direction_deg": 30.0}


def _read_back(obstacle: Box | Cylinder, terrain: dict) -> Box | Cylinder:
    spec = {"terrain": terrain, "obstacles": [json.loads(json.dumps(obstacle.to_spec()))]}
    (out,) = scene_from_spec(json.dumps(spec)).obstacles
    return out


@pytest.mark.parametrize("terrain", [{"type": "flat"}, SLOPE], ids=["flat", "slope"])
def test_random_obstacles_round_trip_through_their_spec(terrain: dict) -> None:
    rng = np.random.default_rng(7)
    for _ in range(50):
        c = rng.uniform(-5, 5, 3)
        box = Box((c[0], c[1], c[2]), tuple(rng.uniform(0.05, 3, 3)), float(rng.uniform(-math.pi, math.pi)))
        got = _read_back(box, terrain)
        assert isinstance(got, Box)
        assert got.center == box.center and got.size == box.size
        assert got.yaw == pytest.approx(box.yaw, abs=1e-15)  # through degrees and back
        lo = float(rng.uniform(-2, 1))
        cyl = Cylinder((c[0], c[1]), float(rng.uniform(0.05, 1)), lo, lo + float(rng.uniform(0.01, 3)))
        assert _read_back(cyl, terrain) == cyl  # absolute bounds: the terrain plays no part


def test_a_cylinder_standing_on_the_terrain_keeps_its_bounds_through_to_spec() -> None:
    spec = {"terrain": SLOPE, "obstacles": [{"type": "cylinder", "center": [2.0, 1.0], "radius": 0.4, "height": 1.0}]}
    (cyl,) = scene_from_spec(spec).obstacles
    assert isinstance(cyl, Cylinder) and cyl.z_hi - cyl.z_lo > 1.0  # it reaches below the slope
    assert _read_back(cyl, SLOPE) == cyl


@pytest.mark.parametrize(
    "fields, match",
    [
        ({"height": 1.0, "z_lo": 0.0, "z_hi": 1.0}, r"obstacles\[0\]: a cylinder needs either 'height' or both"),
        ({"height": 1.0, "z_hi": 1.0}, r"obstacles\[0\]: a cylinder needs either 'height' or both"),
        ({}, r"obstacles\[0\]: a cylinder needs either 'height' or both"),
        ({"z_lo": 0.0}, r"obstacles\[0\]\.z_hi: missing"),
        ({"z_hi": 1.0}, r"obstacles\[0\]\.z_lo: missing"),
        ({"z_lo": 1.0, "z_hi": 1.0}, r"obstacles\[0\]\.z_hi: must be > z_lo \(1\.0\), got 1\.0"),
        ({"z_lo": 2.0, "z_hi": 1.0}, r"obstacles\[0\]\.z_hi: must be > z_lo \(2\.0\), got 1\.0"),
        ({"z_lo": float("nan"), "z_hi": 1.0}, r"obstacles\[0\]\.z_lo: expected a finite number, got nan"),
        ({"z_lo": 0.0, "z_hi": "high"}, r"obstacles\[0\]\.z_hi: expected a finite number, got 'high'"),
    ],
)
def test_cylinder_bounds_errors_say_where_and_what(fields: dict, match: str) -> None:
    spec = {"obstacles": [{"type": "cylinder", "center": [0.0, 0.0], "radius": 0.3, **fields}]}
    with pytest.raises(SceneError, match=match):
        scene_from_spec(spec, "s.json")
