"""The planner: scenes validated, rolls certified against brute force, plans that reach the
goal and pass the independent checker, unreachable goals reported, determinism, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from larkit.check import check_trajectory
from larkit.check_obstacles import point_distance
from larkit.constraints.obstacles import Box, Cylinder
from larkit.errors import InfeasibleStartError, InputError
from larkit.kinematics import centre_of_mass
from larkit.locomotion.rolling import roll_until_supported, rotate_about_axis
from larkit.outputs.html import viewer_data
from larkit.outputs.view import view
from larkit.planning import PlanOptions, SearchOptions, plan
from larkit.planning.output import write_plan
from larkit.planning.primitives import certify_roll
from larkit.robots import get_robot
from larkit.scene import SceneError, get_scene, list_scenes, scene_from_spec
from larkit.tolerances import TOL
from larkit.trajectory import load_trajectory


def small_scene(**kw) -> dict:
    return {"name": "test", "terrain": {"type": "flat"}, "start": [0.5, 0.3], "goal": [2.2, 0.3]} | kw


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"terrain": {"type": "hills"}}, r"terrain.type: expected 'flat'"),
        ({"terrain": {"type": "slope"}}, r"terrain.degrees: missing"),
        ({"terrain": {"type": "slope", "degrees": 95}}, r"terrain.degrees: must be within"),
        ({"terrain": {"type": "heightmap", "resolution": 0.5}}, r"exactly one of 'file' and 'heights'"),
        ({"terrain": {"type": "heightmap", "file": "nope.npy", "resolution": 0.5}}, r"terrain.file: no such file"),
        ({"obstacles": [{"type": "box", "center": [0, 0], "size": [1, 1, 1]}]}, r"obstacles\[0\].center: expected 3"),
        ({"obstacles": [{"type": "box", "center": [0, 0, 0], "size": [1, 0, 1]}]}, r"obstacles\[0\].size: every"),
        ({"obstacles": [{}, {"type": "cylinder", "center": [0, 0], "radius": -1, "height": 1}]}, r"obstacles\[0\]"),
        ({"obstacles": [{"type": "cylinder", "center": [0, 0], "radius": -1, "height": 1}]}, r"obstacles\[0\].radius"),
        ({"obstacles": [{"type": "cone"}]}, r"obstacles\[0\].type: expected 'box' or 'cylinder'"),
        ({"goal": [1, float("nan")]}, r"goal: expected 2 finite numbers"),
        ({"goal_tolerance": 0}, r"goal_tolerance: must be > 0"),
        ({"colour": "red"}, r"colour: unknown key"),
        ({"obstacles": {"type": "box"}}, r"obstacles: expected a list"),
    ],
)
def test_scene_errors_say_where_and_what(spec: dict, match: str) -> None:
    with pytest.raises(SceneError, match=match) as info:
        scene_from_spec(small_scene() | spec, "s.json")
    msg = str(info.value)
    assert msg.startswith("s.json: ") and "\n" not in msg


def test_scene_round_trip_and_heightmap_file(tmp_path: Path) -> None:
    grid = np.random.default_rng(0).uniform(0, 0.1, (5, 6))
    np.save(tmp_path / "h.npy", grid)
    np.savetxt(tmp_path / "h.csv", grid, delimiter=",")
    for name in ("h.npy", "h.csv"):
        spec = small_scene(terrain={"type": "heightmap", "file": name, "resolution": 0.5, "origin": [-1, -1]})
        (tmp_path / "s.json").write_text(json.dumps(spec))
        from larkit.scene import load_scene

        sc = load_scene(tmp_path / "s.json")
        again = scene_from_spec(json.dumps(sc.to_spec()))  # self-contained: the grid is embedded
        np.testing.assert_allclose(again.terrain.heights, grid, atol=1e-12)  # type: ignore[attr-defined]
    assert len(list_scenes()) >= 10
    for name, _ in list_scenes():
        assert get_scene(name).goal is not None


def test_cylinder_stands_on_the_terrain() -> None:
    sc = get_scene("cylinders")
    for o in sc.obstacles:
        assert isinstance(o, Cylinder)
        h = float(sc.terrain.height(np.array([o.center]))[0])
        assert o.z_lo < h - 0.5 and o.z_hi == pytest.approx(h + 1.0)


def test_roll_certificate_is_a_lower_bound() -> None:
    """The certified bound along a roll is never above the dense-sampled minimum, and tight."""
    robot = get_robot("octahedron")
    pos = robot.positions.copy()
    top = pos[:, 2] > 0.1
    pos[top, 0] += 0.7  # lean: the centre of mass leaves the support triangle
    roll = roll_until_supported(pos, robot.masses)
    assert roll.rolled
    rng = np.random.default_rng(2)
    n_not_ok = 0
    for _ in range(4):
        c = roll.positions.mean(axis=0) + rng.normal(scale=0.6, size=3)
        box = Box((float(c[0]), float(c[1]), float(c[2])), tuple(rng.uniform(0.1, 0.5, 3)), float(rng.uniform(0, 3)))
        ok, bound = certify_roll(robot, pos, roll, (box,))
        # dense samples along each rotation and along each actuator (independent distances)
        worst = np.inf
        p = pos
        s = np.linspace(0.0, 1.0, 101)
        for angle, pivot in zip(roll.angles, roll.pivots, strict=True):
            for th in np.linspace(0.0, angle, 201):
                q = rotate_about_axis(p, pivot.point, pivot.axis, th)
                a, b = q[robot.edges[:, 0]], q[robot.edges[:, 1]]
                pts = a[:, None, :] + s[None, :, None] * (b - a)[:, None, :]
                worst = min(worst, float(point_distance(pts, box).min()) - robot.limits.diameter / 2)
            p = rotate_about_axis(p, pivot.point, pivot.axis, angle)
        assert ok == (bound >= 0)
        if ok:
            assert bound <= worst + 1e-9  # a lower bound
        else:
            # a witness: a value at some angle of the roll, so within the dense samples'
            # Lipschitz slack (r_max x the sample spacing of the angle) of their minimum
            radii = [np.linalg.norm(pos - pv.point, axis=1).max() for pv in roll.pivots]  # rigid: any frame
            slack = max(r * a / 200 for r, a in zip(radii, roll.angles, strict=True))
            assert worst <= bound + slack
        if worst > 0.05:
            assert ok
        n_not_ok += not ok
    assert n_not_ok >= 1  # both branches are exercised


def _opts(nodes: int = 30, seed: int = 0, strategy: str = "astar") -> PlanOptions:
    return PlanOptions(search=SearchOptions(max_nodes=nodes, seed=seed, strategy=strategy))


def test_plan_reaches_a_near_goal_and_passes_the_checker(tmp_path: Path) -> None:
    robot = get_robot("octahedron")
    scene = scene_from_spec(
        small_scene(obstacles=[{"type": "cylinder", "center": [2.0, -1.5], "radius": 0.3, "height": 1}])
    )
    res = plan(robot, scene, options=_opts())
    assert res.reached and res.reason == "reached"
    assert res.distance_to_goal <= scene.goal_tolerance
    summary = write_plan(res, tmp_path / "run")
    for key in (
        "reached",
        "distance_to_goal_m",
        "rolls",
        "steps",
        "nodes_expanded",
        "plan_time_s",
        "max_constraint_violation",
    ):
        assert key in summary
    assert summary["check_ok"] and summary["max_constraint_violation"] <= TOL.feasibility_atol
    traj = load_trajectory(tmp_path / "run" / "trajectory.npz")
    assert json.loads(traj.scene)["obstacles"][0]["type"] == "cylinder"  # type: ignore[arg-type]
    report = check_trajectory(traj)
    assert report.ok and "obstacle" in {c.name for c in report.results}
    assert (tmp_path / "run" / "plan.png").stat().st_size > 0
    # the viewer of the run draws the scene's obstacle (tests/test_scene_draw.py checks the meshes)
    doc = viewer_data(view(traj))
    assert doc["scene_name"] == "test" and [o["type"] for o in doc["obstacles"]] == ["cylinder"]
    supports = json.loads((tmp_path / "run" / "plan.json").read_text())["supports"]
    assert len(supports) == len(res.search.path)
    # determinism: the same inputs and seed give the same frames
    again = plan(robot, scene, options=_opts())
    np.testing.assert_array_equal(again.positions, res.positions)


def test_checker_catches_a_frame_inside_an_obstacle(tmp_path: Path) -> None:
    robot = get_robot("octahedron")
    scene = scene_from_spec(
        small_scene(obstacles=[{"type": "box", "center": [3.0, 0.3, 0.0], "size": [0.4, 0.4, 2.0]}])
    )
    res = plan(robot, scene, goal=(1.6, 0.3), options=_opts(10))
    assert res.reached
    res.positions = res.positions.copy()
    res.positions[-1, :, 0] += 3.0 - float(centre_of_mass(res.positions[-1], robot.masses)[0])  # into the box
    summary = write_plan(res, tmp_path / "bad", figure=False)
    # an actuator passes through the box: distance 0, so g = -diameter / 2
    assert not summary["check_ok"] and summary["max_constraint_violation"] == pytest.approx(robot.limits.diameter / 2)


def test_infeasible_start_is_named() -> None:
    scene = scene_from_spec(small_scene(obstacles=[{"type": "box", "center": [0.5, 0.3, 0.0], "size": [1.2, 1.2, 3]}]))
    with pytest.raises(InfeasibleStartError, match="obstacle 0"):
        plan(get_robot("octahedron"), scene, options=_opts())
    with pytest.raises(InputError, match="goal"):
        plan(get_robot("octahedron"), scene_from_spec(small_scene(goal=None)), options=_opts())


def test_tree_search_reaches_the_goal_certified_and_deterministic(tmp_path: Path) -> None:
    """The PRT-like tree over the same certified edges: reaches, passes the checker, seeded."""
    robot = get_robot("octahedron")
    scene = scene_from_spec(
        small_scene(obstacles=[{"type": "cylinder", "center": [2.0, -1.5], "radius": 0.3, "height": 1}])
    )
    res = plan(robot, scene, options=_opts(strategy="tree"))
    assert res.reached and res.distance_to_goal <= scene.goal_tolerance
    summary = write_plan(res, tmp_path / "run", figure=False)
    assert summary["check_ok"] and summary["max_constraint_violation"] <= TOL.feasibility_atol
    report = check_trajectory(load_trajectory(tmp_path / "run" / "trajectory.npz"))
    assert report.ok and "obstacle" in {c.name for c in report.results}
    # every node of the path is the child of the one before it (a tree path), edges tried >= nodes
    assert [n.parent for n in res.search.path[1:]] == [n.index for n in res.search.path[:-1]]
    assert res.search.edges_tried >= res.search.nodes_expanded >= len(res.search.path) - 1
    again = plan(robot, scene, options=_opts(strategy="tree"))
    np.testing.assert_array_equal(again.positions, res.positions)


def test_unreachable_goal_in_a_closed_box_is_reported() -> None:
    """Walls all round the goal: the search ends (budget or exhausted region), never reaches it."""
    walls = [
        {"type": "box", "center": [2.6, 0.3, 0.0], "size": [0.2, 3.0, 2.0]},
        {"type": "box", "center": [5.4, 0.3, 0.0], "size": [0.2, 3.0, 2.0]},
        {"type": "box", "center": [4.0, -1.2, 0.0], "size": [3.0, 0.2, 2.0]},
        {"type": "box", "center": [4.0, 1.8, 0.0], "size": [3.0, 0.2, 2.0]},
    ]
    scene = scene_from_spec(small_scene(goal=[4.0, 0.3], obstacles=walls))
    for strategy in ("astar", "tree"):
        res = plan(get_robot("octahedron"), scene, options=_opts(4, strategy=strategy))
        assert not res.reached and res.reason in ("node_budget", "exhausted"), strategy
        assert res.search.nodes_expanded <= 4
        assert res.distance_to_goal > 1.0
        # the edge budget (load-independent) ends it after exactly that many edges
        few = PlanOptions(search=SearchOptions(max_nodes=50, max_edges=3, strategy=strategy))
        res = plan(get_robot("octahedron"), scene, options=few)
        assert (res.reached, res.reason, res.search.edges_tried) == (False, "edge_budget", 3), strategy


@pytest.mark.slow
def test_wall_forces_a_detour_to_the_open_side(tmp_path: Path) -> None:
    """The wall at x = 3 spans y = -6 to 1.6: the only way is round its +y end."""
    scene = get_scene("wall-detour")
    res = plan(get_robot("octahedron"), scene, options=_opts(150))
    assert res.reached and res.distance_to_goal <= scene.goal_tolerance
    com = res.com
    assert com[0, 0] < 2.9 and com[-1, 0] > 3.1  # it started before the wall and ended past it
    # where the centre of mass's path (frames joined by straight lines) crosses x = 3
    x, y = com[:, 0] - 3.0, com[:, 1]
    k = np.flatnonzero(np.sign(x[:-1]) != np.sign(x[1:]))
    crossings = y[k] + (y[k + 1] - y[k]) * (-x[k]) / (x[k + 1] - x[k])
    assert crossings.size >= 1 and np.all(crossings > 1.6)  # round the open end, every time
    summary = write_plan(res, tmp_path / "run", figure=False)
    assert summary["check_ok"] and check_trajectory(load_trajectory(tmp_path / "run" / "trajectory.npz")).ok


def test_cli_scenes_and_bad_input(tmp_path: Path) -> None:
    run = [sys.executable, "-m", "larkit"]
    out = subprocess.run([*run, "scenes"], capture_output=True, text=True, check=True)
    assert "wall-gap" in out.stdout and "narrow-passage" in out.stdout
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(small_scene(goal_tolerance=-1)))
    for args, msg in (
        (["plan", "octahedron", "--scene", str(bad)], "goal_tolerance"),
        (["plan", "octahedron", "--scene", "nowhere"], "scene 'nowhere'"),
        (["plan", "octahedron", "--scene", "flat", "--goal", "1"], "--goal"),
        (["plan", "octahedron", "--scene", "flat", "--max-nodes", "0"], "--max-nodes"),
        (["plan", "octahedron", "--scene", "flat", "--search", "bfs"], "--search: expected one of astar, tree"),
    ):
        r = subprocess.run([*run, *args, "--out", str(tmp_path / "o")], capture_output=True, text=True)
        assert r.returncode == 2, (args, r.stderr)
        assert msg in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_top_level_api_takes_names() -> None:
    import larkit

    res = larkit.plan("octahedron", "flat", goal=(1.6, 0.3), options=_opts(5))
    assert res.reached and res.scene.name == "flat" and res.robot.name == "octahedron"
