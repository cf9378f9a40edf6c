"""The scene in the outputs: obstacle meshes against the solids they draw, polygon clipping
against brute force, the figures' artists and the viewer's data against the scene."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from larkit.constraints.obstacles import Box, Cylinder
from larkit.outputs._synthetic import synthetic_trajectory
from larkit.outputs.html import viewer_data
from larkit.outputs.scene_mesh import CYLINDER_SIDES, clip_polygon, obstacle_meshes
from larkit.outputs.view import view
from larkit.scene import scene_from_spec

SPEC = {
    "name": "drawn",
    "terrain": {"type": "slope", "degrees": 4.0, "direction_deg": 30},
    "obstacles": [
        {"type": "box", "center": [0.5, 0.9, 0.3], "size": [0.4, 0.2, 0.6], "yaw_deg": 30},
        {"type": "cylinder", "center": [1.8, -0.1], "radius": 0.2, "height": 0.6},
        {"type": "box", "center": [9.0, 9.0, 0.5], "size": [0.3, 0.3, 1.0], "yaw_deg": 0},  # far out of view
    ],
    "start": [0.0, 0.0],
    "goal": [2.0, 1.0],
}


def scene_trajectory() -> dict:
    """The synthetic run recorded in SPEC, as the planner records it (scene and terrain keys)."""
    tr = synthetic_trajectory("locomotion", n_frames=20)
    scene = scene_from_spec(SPEC)
    tr["scene"] = json.dumps(scene.to_spec())
    tr["terrain"] = json.dumps(scene.terrain.to_spec())
    return tr


def _inside_box(p: np.ndarray, o: Box) -> np.ndarray:
    """Coordinates of ``p`` in the box's frame over its half sizes (|.| <= 1 inside)."""
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    d = p - np.asarray(o.center)
    local = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]])
    return local / (0.5 * np.asarray(o.size))


def test_meshes_lie_on_the_solids_and_share_their_bounds() -> None:
    rng = np.random.default_rng(5)
    scene = scene_from_spec(SPEC)
    for _ in range(30):
        box = Box(tuple(rng.normal(size=3)), tuple(rng.uniform(0.1, 2.0, 3)), float(rng.uniform(-4, 4)))
        (mesh,) = obstacle_meshes([box])
        u = _inside_box(mesh["vertices"], box)
        np.testing.assert_allclose(np.abs(u), 1.0, atol=1e-12)  # every corner is a corner
        assert len({tuple(np.sign(r).astype(int)) for r in u}) == 8
        lo, hi = box.aabb()
        np.testing.assert_allclose(mesh["vertices"].min(axis=0), lo, atol=1e-12)
        np.testing.assert_allclose(mesh["vertices"].max(axis=0), hi, atol=1e-12)
        # each face is a planar quad of four corners sharing one coordinate sign
        for f in mesh["faces"]:
            assert len(f) == 4 and np.any(np.all(np.sign(u[f]) == np.sign(u[f][0]), axis=0))
    for o in scene.obstacles:
        if isinstance(o, Cylinder):
            (mesh,) = obstacle_meshes([o], scene.terrain)
            v = mesh["vertices"]
            np.testing.assert_allclose(np.hypot(v[:, 0] - o.center[0], v[:, 1] - o.center[1]), o.radius, atol=1e-12)
            lo, hi = o.aabb()
            np.testing.assert_allclose(v[:, :2].min(axis=0), lo[:2], atol=1e-15)
            np.testing.assert_allclose(v[:, :2].max(axis=0), hi[:2], atol=1e-15)
            # drawn from the lowest ground under its rim (sampled densely here) to its top
            th = np.linspace(0, 2 * np.pi, 2001)
            rim = np.column_stack([o.center[0] + o.radius * np.cos(th), o.center[1] + o.radius * np.sin(th)])
            ground = float(np.min(scene.terrain.height(rim)))
            assert v[:, 2].max() == o.z_hi
            assert ground - 1e-3 <= v[:, 2].min() <= ground + 1e-3
            assert len(mesh["faces"]) == CYLINDER_SIDES + 2


def test_clip_polygon_against_brute_force() -> None:
    """Clipped polygons: inside the box, and their area agrees with a dense point count."""
    rng = np.random.default_rng(11)
    lo, hi = np.array([-0.5, -0.5, -0.5]), np.array([0.5, 0.5, 0.5])
    for _ in range(40):
        # a random square in the plane z = z0
        z0 = float(rng.uniform(-0.4, 0.4))
        c, a, th = rng.uniform(-0.8, 0.8, 2), float(rng.uniform(0.2, 1.2)), float(rng.uniform(0, np.pi))
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * a / 2
        rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        sq = np.column_stack([corners @ rot.T + c, np.full(4, z0)])
        out = clip_polygon(sq, lo, hi)
        assert np.all(out >= lo - 1e-12) and np.all(out <= hi + 1e-12)
        # area of the clipped polygon (shoelace) vs the fraction of grid points in both
        g = np.linspace(-0.5, 0.5, 401)[:-1] + 1.25e-3
        X, Y = np.meshgrid(g, g)
        loc = (np.column_stack([X.ravel(), Y.ravel()]) - c) @ rot
        inside = np.all(np.abs(loc) <= a / 2, axis=1)
        brute = inside.mean() * 1.0
        x, y = out[:, 0], out[:, 1]
        area = 0.0 if len(out) < 3 else 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        assert area == pytest.approx(brute, abs=6e-3)
    assert clip_polygon(sq + np.array([5.0, 0.0, 0.0]), lo, hi).shape == (0, 3)


def test_figure_draws_the_obstacles_in_view() -> None:
    import matplotlib.pyplot as plt

    from larkit.outputs.figures import draw_robot_3d

    tv = view(scene_trajectory())
    scene = scene_from_spec(SPEC)
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    span = 3.0  # a cube of 3 m round the robot's middle holds the first two obstacles
    draw_robot_3d(ax, tv, 10, span=span, color="length")
    drawn = {c.get_gid(): c for c in ax.collections if (c.get_gid() or "").startswith("obstacle:")}
    assert set(drawn) == {"obstacle:0", "obstacle:1"}  # the far box is outside the view
    for key, coll in drawn.items():
        o = scene.obstacles[int(key.split(":")[1])]
        # the artist's own 3-D polygons (padded to one length; the padding flagged invalid)
        faces, pad = np.asarray(coll._faces), np.asarray(coll._invalid_vertices)
        pts = faces[~np.broadcast_to(pad, faces.shape[:2])] if pad.ndim else faces.reshape(-1, 3)
        lo, hi = o.aabb()
        np.testing.assert_allclose(pts[:, :2].min(axis=0), lo[:2], atol=1e-9)
        np.testing.assert_allclose(pts[:, :2].max(axis=0), hi[:2], atol=1e-9)
        assert pts[:, 2].max() == pytest.approx(hi[2], abs=1e-9)
    plt.close(fig)


def test_viewer_data_holds_the_scene() -> None:
    doc = viewer_data(view(scene_trajectory()))
    scene = scene_from_spec(SPEC)
    assert doc["scene_name"] == "drawn" and len(doc["obstacles"]) == 3
    for o, d in zip(scene.obstacles, doc["obstacles"], strict=True):
        v = np.array(d["vertices"])
        lo, hi = o.aabb()
        np.testing.assert_allclose(v[:, :2].min(axis=0), lo[:2], atol=1e-6)
        np.testing.assert_allclose(v[:, :2].max(axis=0), hi[:2], atol=1e-6)
    # the terrain grid reaches under the far obstacle, and holds the slope's heights
    t = doc["terrain"]
    assert t["x1"] >= 9.15 and t["y1"] >= 9.15
    X, Y = np.meshgrid(np.linspace(t["x0"], t["x1"], t["n"]), np.linspace(t["y0"], t["y1"], t["n"]))
    want = scene.terrain.height(np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
    np.testing.assert_allclose(t["heights"], want, atol=1e-6)
    assert np.ptp(want) > 0.5
    # no scene: no obstacles, as before
    assert viewer_data(view(synthetic_trajectory()))["obstacles"] == []
