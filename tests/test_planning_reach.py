"""Planning's reach (issue 17, part B): the grid cost-to-go against independent distances,
the contacts a lattice may lift, a lattice robot rolling over flat ground with every frame
checked, the time budget held inside an expansion, the summary's violations per kind."""

from __future__ import annotations

import heapq
import math
import types
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import larkit.planning.primitives as primitives
import larkit.planning.search as search_mod
from larkit.check import check_trajectory
from larkit.constraints.obstacles import Box, Cylinder
from larkit.kinematics import centre_of_mass
from larkit.locomotion.contacts import contact_vertices, height_above_ground
from larkit.locomotion.lifting import liftable_contacts
from larkit.planning import PlanOptions, SearchOptions, plan
from larkit.planning.heuristic import GridHeuristic, footprint_distance
from larkit.planning.output import write_plan
from larkit.planning.planner import place_in_scene
from larkit.planning.primitives import drive, make_controller
from larkit.robots import get_robot
from larkit.scene import get_scene, scene_from_spec
from larkit.tolerances import TOL
from larkit.trajectory import load_trajectory

WALL = Box((3.0, -2.2, 0.6), (0.2, 7.6, 1.2), 0.3)
POST = Cylinder((1.5, 1.0), 0.4, -1.0, 1.0)


def test_footprint_distance_against_dense_samples() -> None:
    rng = np.random.default_rng(7)
    pts = rng.uniform(-6, 8, size=(60, 2))
    for o in (WALL, POST):
        if isinstance(o, Box):  # the footprint sampled in the box's own frame, then turned
            u, v = np.meshgrid(np.linspace(-0.1, 0.1, 21), np.linspace(-3.8, 3.8, 761))
            c, s = math.cos(o.yaw), math.sin(o.yaw)
            fp = np.stack([c * u.ravel() - s * v.ravel(), s * u.ravel() + c * v.ravel()], 1) + o.center[:2]
            spacing = 0.01
        else:
            r, t = np.meshgrid(np.linspace(0, o.radius, 21), np.linspace(0, 2 * np.pi, 1001))
            fp = np.stack([r.ravel() * np.cos(t.ravel()), r.ravel() * np.sin(t.ravel())], 1) + o.center
            spacing = max(o.radius * 2 * np.pi / 1000, o.radius / 20)
        brute = np.min(np.linalg.norm(pts[:, None, :] - fp[None, :, :], axis=2), axis=1)
        got = footprint_distance(pts, o)
        assert np.all(got <= brute + 1e-12)  # samples of the footprint are never nearer than it
        np.testing.assert_allclose(got, brute, atol=spacing)


def _dijkstra_by_hand(h: GridHeuristic, blocked_cost: float) -> np.ndarray:
    """A second, plain heapq Dijkstra over the same cells (blocked from footprint_distance)."""
    w = np.where(h.blocked, blocked_cost, 1.0)
    dist = np.full((h.ny, h.nx), np.inf)
    gi, gj = h._cell(h.goal)
    dist[gj, gi] = 0.0
    heap = [(0.0, gj, gi)]
    while heap:
        d, j, i = heapq.heappop(heap)
        if d > dist[j, i]:
            continue
        for dj in (-1, 0, 1):
            for di in (-1, 0, 1):
                a, b = j + dj, i + di
                if (di or dj) and 0 <= a < h.ny and 0 <= b < h.nx:
                    nd = d + 0.5 * (w[j, i] + w[a, b]) * h.res * math.hypot(di, dj)
                    if nd < dist[a, b]:
                        dist[a, b] = nd
                        heapq.heappush(heap, (nd, a, b))
    return dist


def test_grid_field_is_the_octile_distance_in_the_open_and_matches_a_second_dijkstra() -> None:
    goal = np.array([5.5, 0.3])
    open_h = GridHeuristic(goal, (-2.0, -3.0, 7.0, 4.0), [], inflate=0.4, resolution=0.25)
    j, i = np.mgrid[0 : open_h.ny, 0 : open_h.nx]
    gi, gj = open_h._cell(goal)
    dx, dy = np.abs(i - gi), np.abs(j - gj)
    octile = open_h.res * (np.maximum(dx, dy) + (math.sqrt(2) - 1) * np.minimum(dx, dy))
    np.testing.assert_allclose(open_h.field, octile, rtol=1e-12, atol=1e-12)
    walled = GridHeuristic(goal, (-2.0, -7.0, 9.0, 5.0), [WALL, POST], inflate=0.4, resolution=0.25, blocked_cost=20)
    assert walled.blocked.any()
    np.testing.assert_allclose(walled.field, _dijkstra_by_hand(walled, 20.0), rtol=1e-12)
    # every blocked cell really is within the inflation of a footprint, every free one is not
    pts = walled.origin + walled.res * np.stack(np.meshgrid(np.arange(walled.nx), np.arange(walled.ny)), -1).reshape(
        -1, 2
    )
    near = np.minimum(footprint_distance(pts, WALL), footprint_distance(pts, POST)) <= 0.4
    np.testing.assert_array_equal(walled.blocked.ravel(), near)


def test_grid_heuristic_goes_round_the_open_end_of_a_wall() -> None:
    """The hand scene: a wall at x = 3 from y = -6 to 1.6, start (0.5, 0.3), goal (5.5, 0.3)."""
    goal, start = np.array([5.5, 0.3]), np.array([0.5, 0.3])
    wall = Box((3.0, -2.2, 0.6), (0.2, 7.6, 1.2))
    h = GridHeuristic(goal, (-2.0, -9.0, 9.0, 5.0), [wall], inflate=0.4, resolution=0.1)
    corner = np.array([3.0, 1.6 + 0.4])  # the inflated wall's open end
    shortest = float(np.hypot(*(corner - start)) + np.hypot(*(goal - corner)))  # round the end, taut string
    assert shortest - 2 * h.res <= h(start) <= 1.083 * shortest + 2 * h.res  # octile: at most 8.3 % longer
    assert h(start) > np.hypot(*(goal - start)) + 1.0  # much more than the straight line through the wall
    aim = h.waypoint(start, 3.0)
    assert aim[1] > 1.6 and aim[0] < 3.2  # toward the open end, before the wall
    np.testing.assert_array_equal(h.waypoint(goal + 0.05, 3.0), goal)  # near the goal: the goal itself
    # the aim from anywhere (inside the inflated margin too) is seen without crossing the wall
    rng = np.random.default_rng(5)
    s = np.linspace(0.0, 1.0, 400)[:, None]
    for xy in rng.uniform([-1.0, -5.0], [8.0, 4.0], size=(40, 2)):
        if footprint_distance(xy, wall)[0] == 0.0:
            continue
        aim = h.waypoint(xy, 3.0)
        assert np.all(footprint_distance(xy + s * (aim - xy), wall) > 0.0), (xy, aim)
        if xy[0] > 3.2:  # past the wall the goal is in plain sight
            np.testing.assert_array_equal(aim, goal)
    open_h = GridHeuristic(goal, (-2.0, -3.0, 7.0, 4.0), [], inflate=0.4, resolution=0.1)
    np.testing.assert_array_equal(open_h.waypoint(start, 3.0), goal)  # open ground: straight at the goal


def _hull_margin(points: np.ndarray, xy: np.ndarray) -> float:
    """Signed distance of ``xy`` inside the convex hull of ``points`` (scipy's facets)."""
    hull = ConvexHull(points)
    return float(-np.max(hull.equations[:, :2] @ xy + hull.equations[:, 2]))


def test_liftable_contacts_keep_the_centre_of_mass_inside_and_are_the_trailing_ones() -> None:
    octa = get_robot("octahedron")
    pos = place_in_scene(octa, get_scene("flat"))
    c = contact_vertices(pos, None)
    assert c.size == 3 and liftable_contacts(pos, c, centre_of_mass(pos, octa.masses)[:2], np.ones(2), 0.05).size == 0
    lat = get_robot("octet-2x2x1")
    pos = place_in_scene(lat, get_scene("flat"))
    c = contact_vertices(pos, None)
    assert c.size == 13
    rng = np.random.default_rng(3)
    for _ in range(20):
        d = rng.normal(size=2)
        com = centre_of_mass(pos, lat.masses)[:2] + rng.uniform(-0.8, 0.8, 2)
        margin = float(rng.uniform(0.02, 0.3))
        free = liftable_contacts(pos, c, com, d, margin)
        held = np.setdiff1d(c, free)
        along = pos[:, :2] @ (d / np.linalg.norm(d))
        if free.size:
            assert along[free].max() <= along[held].min() + 1e-12  # the trailing ones
            assert _hull_margin(pos[held, :2], com) >= margin - 1e-12
        # releasing the next one would break the margin (or leave fewer than three)
        nxt = held[np.argmin(along[held])]
        rest = np.setdiff1d(held, [nxt])
        if rest.size >= 3 and np.linalg.matrix_rank(pos[rest, :2] - pos[rest[0], :2]) == 2:
            assert _hull_margin(pos[rest, :2], com) < margin + 1e-12


def test_a_lattice_robot_rolls_over_flat_ground_and_every_frame_passes_the_checker(tmp_path: Path) -> None:
    lat = get_robot("octet-2x2x1")
    scene = get_scene("flat")
    pos = place_in_scene(lat, scene)
    ctl = make_controller(lat, scene.terrain, (), PlanOptions().locomotion)
    target = centre_of_mass(pos, lat.masses)[:2] + np.array([5.0, 0.0])
    held_all = drive(ctl, pos, target, goal=None, goal_tolerance=0.3, max_steps=40, lift=False)
    assert held_all.status in ("infeasible", "stalled")  # all 13 contacts held: it cannot tip
    edge = drive(ctl, pos, target, goal=None, goal_tolerance=0.3, max_steps=40)
    assert edge.status == "rolled" and edge.frames[-1].rolled
    start_contacts = contact_vertices(pos, None)
    lifted = [
        np.max(height_above_ground(f.positions[start_contacts], None)) > TOL.contact_atol
        for f in edge.frames
        if not f.rolled
    ]
    assert any(lifted)  # it tipped because trailing contacts rose
    assert centre_of_mass(edge.frames[-1].positions, lat.masses)[0] > centre_of_mass(pos, lat.masses)[0] + 1.0
    # a plan over flat ground to just past the first roll: it rolls, reaches, and its
    # trajectory passes the independent checker (the planner's own edge, aimed by the grid)
    near = scene_from_spec({"name": "near", "terrain": {"type": "flat"}, "start": [0.5, 0.3], "goal": [2.3, 0.3]})
    res = plan(lat, near, options=PlanOptions(search=SearchOptions(max_nodes=10)))
    assert res.reached and res.rolls >= 1
    summary = write_plan(res, tmp_path / "run", figure=False)
    assert summary["check_ok"] and check_trajectory(load_trajectory(tmp_path / "run" / "trajectory.npz")).ok
    kinds = summary["constraint_violation_by_kind"]
    assert kinds["rate_limit"]["unit"] == "m/s" and kinds["ground"]["unit"] == "m"
    metres = [v["violation"] for v in kinds.values() if v["unit"] == "m"]
    assert summary["max_constraint_violation"] == max(metres) and summary["max_constraint_violation_unit"] == "m"


def test_time_budget_holds_inside_an_expansion(monkeypatch: pytest.MonkeyPatch) -> None:
    """A fake clock, one second a reading: the search must stop inside its first edge."""
    readings = iter(range(10**6))
    clock = types.SimpleNamespace(perf_counter=lambda: float(next(readings)))
    monkeypatch.setattr(primitives, "time", clock)
    monkeypatch.setattr(search_mod, "time", clock)
    octa = get_robot("octahedron")
    res = plan(octa, get_scene("flat"), options=PlanOptions(search=SearchOptions(time_budget_s=4.5)))
    # readings: t0 = 0, the loop's check 1, then one per step: 2, 3, 4 and 5 > 4.5 stops the edge
    assert res.reason == "time_budget" and not res.reached
    assert res.search.nodes_expanded == 1 and res.search.edges_tried == 1
    # and drive itself: a deadline already past takes no step
    pos = place_in_scene(octa, get_scene("flat"))
    ctl = make_controller(octa, None, (), PlanOptions().locomotion)
    out = drive(ctl, pos, np.array([5.0, 0.0]), goal=None, goal_tolerance=0.3, max_steps=40, deadline=-1.0)
    assert out.status == "time_budget" and out.steps == 0 and not out.frames


@pytest.mark.parametrize(
    ("opts", "match"),
    [({"heuristic": "manhattan"}, r"heuristic: expected 'grid' or 'euclidean'"), ({"inflate": -1.0}, r"inflate: must")],
)
def test_bad_search_options_are_named(opts: dict, match: str) -> None:
    from larkit.errors import InputError

    with pytest.raises(InputError, match=match):
        plan(get_robot("octahedron"), get_scene("flat"), options=PlanOptions(search=SearchOptions(**opts)))


@pytest.mark.slow
def test_a_lattice_robot_plans_across_the_flat_scene(tmp_path: Path) -> None:
    """octet-2x2x1 over the built-in flat scene, 5 m: several rolls, every frame checked."""
    lat = get_robot("octet-2x2x1")
    scene = get_scene("flat")
    res = plan(lat, scene, options=PlanOptions(search=SearchOptions(max_nodes=30)))
    assert res.reached and res.distance_to_goal <= scene.goal_tolerance and res.rolls >= 3
    summary = write_plan(res, tmp_path / "run", figure=False)
    assert summary["check_ok"] and check_trajectory(load_trajectory(tmp_path / "run" / "trajectory.npz")).ok
