"""``larkit live`` without a browser: the engine's modes, the loop's timing rule, the HTTP API.

Every wait polls for the condition with a generous deadline (never a fixed speed); what is
asserted is where the robot went, what the recording holds, and how the API answers.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from larkit.check import check_trajectory
from larkit.errors import InputError
from larkit.kinematics import lengths
from larkit.live.api import ApiServer
from larkit.live.engine import Engine, Frame, TargetSpec
from larkit.live.loop import LiveLoop, closest_constraint
from larkit.robots import get_robot
from larkit.trajectory import load_trajectory

DEADLINE_S = 120.0


class Client:
    def __init__(self, port: int, token: str | None = None) -> None:
        self.base = f"http://127.0.0.1:{port}"
        self.token = token

    def call(self, method: str, path: str, body: Any = None, raw: bytes | None = None) -> tuple[int, Any]:
        data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
        req = urllib.request.Request(self.base + path, data=data, method=method)
        if self.token:
            req.add_header("Authorization", f"Bearer {self.token}")
        try:
            with urllib.request.urlopen(req, timeout=30) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as exc:
            return exc.code, json.loads(exc.read())

    def post(self, path: str, body: Any = None) -> tuple[int, Any]:
        return self.call("POST", path, {} if body is None else body)

    def state(self) -> dict[str, Any]:
        code, s = self.call("GET", "/api/state")
        assert code == 200, s
        return s


def poll(fn: Any, what: str, deadline_s: float = DEADLINE_S) -> Any:
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        v = fn()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"not within {deadline_s} s: {what}")


@pytest.fixture
def app(tmp_path):
    engine = Engine(get_robot("pyramid34"))
    loop = LiveLoop(engine, 30.0, tmp_path / "rec").start()
    api = ApiServer(loop, "127.0.0.1", 0).start()
    yield loop, Client(api.port)
    api.stop()
    loop.stop()


def test_state_has_the_documented_keys(app):
    _, c = app
    s = c.state()
    for key in ("time", "positions", "com", "mode", "step_time_ms", "closest_constraint", "margin", "rolls",
                "recording", "com_error", "sigma_min", "paused"):  # fmt: skip
        assert key in s, key
    pos = np.array(s["positions"])
    assert pos.shape == (34, 3)
    np.testing.assert_allclose(s["com"], pos.mean(axis=0), atol=1e-12)  # pyramid34 has equal masses
    assert s["mode"] == "drive" and s["recording"] is None


def test_goal_moves_the_com_there_and_the_recording_passes_check(app):
    _, c = app
    s0 = c.state()
    goal = np.array(s0["com"][:2]) + np.array([0.6, 0.2])
    assert c.post("/api/record/start")[0] == 200
    code, out = c.post("/api/goal", {"x": goal[0], "y": goal[1]})
    assert code == 200 and out["goal"] == pytest.approx(goal.tolist())
    poll(lambda: c.state()["com_error"] <= 0.021, "the centre of mass reaches the goal")
    s = c.state()
    assert np.hypot(*(np.array(s["com"][:2]) - goal)) <= 0.021
    assert s["goal_latency_ms"] is not None and s["goal_latency_ms"] > 0
    code, out = c.post("/api/record/stop")
    assert code == 200
    path = Path(out["trajectory"])
    traj = load_trajectory(path)
    assert traj.n_frames > 10
    np.testing.assert_allclose(traj.com[-1], s["com"], atol=1e-9)
    assert check_trajectory(traj).ok
    # The command CSV has one row per frame; the events CSV logs the goal.
    rows = (path.parent / "commands.csv").read_text().strip().splitlines()
    assert len(rows) == traj.n_frames + 1
    assert rows[0].split(",")[:2] == ["time", "L_0"]
    events = (path.parent / "events.csv").read_text()
    assert ",goal," in events
    # The larkit check CLI agrees.
    r = subprocess.run([sys.executable, "-m", "larkit", "check", str(path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_bad_requests_get_400_with_one_line_and_the_loop_goes_on(app):
    _, c = app
    cases = [
        ("/api/goal", {"x": "left", "y": 0}, "x: expected a number"),
        ("/api/goal", {"x": 1.0}, "missing field 'y'"),
        ("/api/mode", {"mode": "fly"}, "mode: expected one of drive, morph, actuator"),
        ("/api/actuator", {"index": 108, "length": 1.0}, "index: expected an actuator number 0..107"),
        ("/api/actuator", {"index": 3, "length": 9.0}, "outside the limits"),
        ("/api/target", {"name": "no-such-shape.stl"}, "no-such-shape.stl"),
        ("/api/target", {"name": "cube", "scale": -1}, "--scale: must be a positive number"),
        ("/api/settings", {"cost": "cheap"}, "cost: expected one of"),
        ("/api/record/stop", {}, "not recording"),
        ("/api/teleport", {}, "no such endpoint"),
    ]
    steps = c.state()["steps"]
    for path, body, msg in cases:
        code, out = c.post(path, body)
        assert code == 400, (path, body, out)
        assert "\n" not in out["error"] and out["error"].startswith(path), out
        assert msg in out["error"], (msg, out)
    for raw, msg in [(b"{x: 1}", "body is not JSON"), (b"[1, 2]", "JSON object"), (b'{"x": NaN, "y": 0}', "finite")]:
        code, out = c.call("POST", "/api/goal", raw=raw)
        assert code == 400 and msg in out["error"], out
    assert c.state()["mode"] == "drive"
    poll(lambda: c.state()["steps"] > steps + 3, "the loop keeps stepping after bad requests")


def test_token_required_on_a_non_local_host(tmp_path):
    loop = LiveLoop(Engine(get_robot("tetrahedron")), 30.0, tmp_path).start()
    api = ApiServer(loop, "127.0.0.1", 0, token="s3cret").start()
    try:
        code, out = Client(api.port).call("GET", "/api/state")
        assert code == 401 and "token" in out["error"]
        assert Client(api.port, "wrong").call("GET", "/api/state")[0] == 401
        assert Client(api.port).post("/api/pause")[0] == 401
        assert not loop.state()["paused"]
        assert Client(api.port, "s3cret").call("GET", "/api/state")[0] == 200
        assert Client(api.port).call("GET", "/api/state?token=s3cret")[0] == 200
    finally:
        api.stop()
        loop.stop()


def test_pause_stops_steps_and_resume_restarts_them(app):
    loop, c = app
    assert c.post("/api/pause") == (200, {"paused": True})
    time.sleep(0.2)  # let a step in flight finish; the count must then stay put
    n = c.state()["steps"]
    assert not loop.wait_step(0.5)  # no step is published while paused
    assert c.state()["steps"] == n and c.state()["paused"]
    assert c.post("/api/resume")[0] == 200
    poll(lambda: c.state()["steps"] > n, "steps resume")


def test_actuator_mode_drives_one_length_to_its_command(app):
    loop, c = app
    robot = loop.engine.robot
    # An actuator off the ground, commanded 10 cm longer.
    pos = np.array(c.state()["positions"])
    z = pos[robot.edges].mean(axis=1)[:, 2]
    k = int(np.argmax(z))
    target = float(lengths(pos, robot.edges)[k]) + 0.1
    assert c.post("/api/mode", {"mode": "actuator"})[0] == 200
    assert c.post("/api/actuator", {"index": k, "length": target})[0] == 200

    poll(lambda: c.state()["status"] == "at length", f"actuator {k} reaches {target:.3f} m")
    p = np.array(c.state()["positions"])
    assert abs(float(lengths(p, robot.edges)[k]) - target) <= 1e-6


def test_morph_mode_lowers_the_energy(app):
    _, c = app
    assert c.post("/api/mode", {"mode": "morph"})[0] == 200
    code, out = c.post("/api/target", {"name": "L", "scale": 1.0, "yaw_deg": 30})
    assert code == 200 and out["target"] == "l-shape"
    first = poll(lambda: c.state()["energy"], "a morph step")
    poll(lambda: c.state()["energy"] < 0.9 * first, "the morph energy falls by 10 %")


def test_engine_target_placement_matches_yaw_and_centre():
    e = Engine(get_robot("pyramid34"))
    e.set_target(TargetSpec("cube", (1.0, 2.0), 1.0, 0.0))
    q0 = e.target_points.copy()
    e.set_target(TargetSpec("cube", (1.0, 2.0), 1.0, 90.0))
    q1 = e.target_points
    np.testing.assert_allclose(q0[:, :2].mean(axis=0), [1.0, 2.0], atol=1e-9)
    np.testing.assert_allclose(q1[:, :2].mean(axis=0), [1.0, 2.0], atol=1e-9)
    # A quarter turn about z maps (x, y) -> (-y, x) around the centre, point by point.
    d0, d1 = q0[:, :2] - [1.0, 2.0], q1[:, :2] - [1.0, 2.0]
    np.testing.assert_allclose(d1, np.c_[-d0[:, 1], d0[:, 0]], atol=1e-9)
    np.testing.assert_allclose(q1[:, 2], q0[:, 2], atol=1e-12)
    with pytest.raises(InputError, match="center"):
        e.set_target(TargetSpec("cube", (1.0,), 1.0, 0.0))
    # Without a centre the target stands over the robot where it is now, not where it started.
    e.positions = e.positions + np.array([5.0, -3.0, 0.0])
    e.set_target(TargetSpec("cube"))
    np.testing.assert_allclose(e.target_points[:, :2].mean(axis=0), e.positions[:, :2].mean(axis=0), atol=1e-9)


@pytest.mark.parametrize("name", ["pyramid34", "octet-2x1x1", "braced-cube"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_closest_constraint_agrees_with_brute_force(name, seed):
    """The pruned search (clearance pairs within the smallest length margin) against all constraints."""
    from larkit.constraints import ConstraintKind, ConstraintOptions, evaluate_constraints

    rng = np.random.default_rng(seed)
    robot = get_robot(name)
    pos = Engine(robot).positions
    pos = pos + rng.normal(scale=0.05, size=pos.shape) * (pos[:, 2:] > 1e-6)  # the feet stay down
    name_, margin = closest_constraint(robot, pos)
    cs = evaluate_constraints(robot, pos, ConstraintOptions(ground=True), within=np.inf)
    keep = ~((cs.kind == ConstraintKind.GROUND) & (cs.values <= 1e-6))
    assert margin == cs.values[keep].min()
    assert name_ == cs.describe(int(np.flatnonzero(keep)[np.argmin(cs.values[keep])]))


def test_a_slow_step_slows_the_loop_and_never_bursts(tmp_path):
    """Steps slower than the period: the next step starts right after, never several at once."""
    engine = Engine(get_robot("tetrahedron"))
    starts: list[float] = []
    done = threading.Event()
    real = engine.step

    def slow_step() -> Frame:
        starts.append(time.perf_counter())
        if len(starts) in (3, 4):
            time.sleep(0.3)  # six periods of 50 ms
        if len(starts) >= 12:
            done.set()
        return real()

    engine.step = slow_step  # type: ignore[method-assign]
    loop = LiveLoop(engine, 20.0, tmp_path).start()
    assert done.wait(DEADLINE_S)
    loop.stop()
    t = np.array(starts[:12])
    # A catching-up schedule would start about six steps back to back after a slow one;
    # on this loop's grid (restarted when late) no three steps ever start within one period.
    assert np.all(t[2:] - t[:-2] >= 0.05), np.diff(t)
    assert t[3] - t[2] >= 0.3 and t[4] - t[3] >= 0.3


def _read_line(proc: subprocess.Popen, pattern: str) -> re.Match:
    assert proc.stdout is not None
    for line in proc.stdout:
        m = re.search(pattern, line)
        if m:
            return m
    raise AssertionError(f"no line matching {pattern!r}; stderr: {proc.stderr.read() if proc.stderr else ''}")


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # as a background job of a non-interactive shell starts


@pytest.mark.parametrize(
    ("sig", "started_ignoring_sigint"), [(signal.SIGINT, False), (signal.SIGINT, True), (signal.SIGTERM, False)]
)
def test_cli_stops_cleanly_on_a_signal_and_saves_the_recording(tmp_path, sig, started_ignoring_sigint):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "larkit", "live", "tetrahedron", "--port", "0", "--api-port", "0",
         "--record-dir", str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        preexec_fn=_ignore_sigint if started_ignoring_sigint else None,
    )  # fmt: skip
    try:
        port = int(_read_line(proc, r"API:\s+http://127\.0\.0\.1:(\d+)/").group(1))
        c = Client(port)
        assert c.post("/api/record/start")[0] == 200
        s = c.state()
        c.post("/api/goal", {"x": s["com"][0] + 0.3, "y": s["com"][1]})
        poll(lambda: c.state()["time"] > 0.5, "a few steps")
        proc.send_signal(sig)
        m = _read_line(proc, r"recording saved to (.+trajectory\.npz)")
        assert proc.wait(timeout=60) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    traj = load_trajectory(m.group(1).strip())
    assert traj.n_frames > 5 and check_trajectory(traj).ok
    assert (Path(m.group(1).strip()).parent / "commands.csv").exists()


def test_cli_bad_input_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(WALL_SCENE | {"obstacles": [WALL | {"size": [0.2, -3.0, 2.0]}]}))
    for args, msg in [
        (["live", "tetrahedron", "--scene", str(bad)], "obstacles[0].size: every"),
        (["live", "no-such-robot"], "no-such-robot"),
        (["live", "tetrahedron", "--scene", "x.json"], "x.json: no such scene file"),
        (["live", "tetrahedron", "--scene", "nowhere"], "scene 'nowhere'"),
        (["live", "tetrahedron", "--scene", "flat", "--terrain", "slope:5"], "--terrain: a scene brings its own"),
        (["live", "tetrahedron", "--rate", "0"], "--rate"),
        (["live", "tetrahedron", "--port", "70000"], "--port"),
    ]:
        r = subprocess.run([sys.executable, "-m", "larkit", *args], capture_output=True, text=True, timeout=120)
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and msg in r.stderr, r.stderr


def test_bad_content_length_and_an_unwritable_record_dir_get_400(tmp_path):
    not_a_dir = tmp_path / "file"
    not_a_dir.write_text("")
    loop = LiveLoop(Engine(get_robot("tetrahedron")), 30.0, not_a_dir).start()
    api = ApiServer(loop, "127.0.0.1", 0).start()
    try:
        code, out = Client(api.port).post("/api/record/start")
        assert code == 400 and "cannot record in" in out["error"], out
        with socket.create_connection(("127.0.0.1", api.port), timeout=30) as s:
            s.sendall(b"POST /api/goal HTTP/1.1\r\nHost: x\r\nContent-Length: -5\r\n\r\n")
            # Read to the end of the reply: headers and body may come in separate packets under load.
            chunks = []
            while chunk := s.recv(4096):
                chunks.append(chunk)
            reply = b"".join(chunks).decode()
        assert reply.startswith("HTTP/1.0 400") and "at most" in reply, reply
        assert loop.running
    finally:
        api.stop()
        loop.stop()


@pytest.mark.parametrize("spec", ["slope:10", "step:0.2"])
def test_terrain_mesh_is_the_height_field_facing_up(spec):
    from larkit.cli.cmd_locomote import parse_terrain
    from larkit.live.ui import terrain_mesh

    robot = get_robot("pyramid34")
    terrain = parse_terrain(spec, robot.positions)
    v, f = terrain_mesh(terrain, np.array([1.0, -2.0]), 4.0, k=21)
    assert v.shape == (21 * 21, 3) and f.shape == (2 * 20 * 20, 3)
    np.testing.assert_array_equal(v[:, 2], terrain.height(v[:, :2]))
    assert v[:, 0].min() == -3.0 and v[:, 0].max() == 5.0 and v[:, 1].min() == -6.0 and v[:, 1].max() == 2.0
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    normal = np.cross(b - a, c - a)
    assert np.all(normal[:, 2] > 0)  # every triangle faces up: the ground is seen from above
    # The triangles tile the square: their projected areas sum to its area.
    assert 0.5 * np.abs(normal[:, 2]).sum() == pytest.approx(64.0)


# ---- a scene (issue 17): its terrain, start and obstacles in every step ----
WALL = {"type": "box", "center": [2.1, 0.3, 0.0], "size": [0.2, 3.0, 2.0], "yaw_deg": 0}
WALL_SCENE = {"name": "wall", "terrain": {"type": "flat"}, "obstacles": [WALL], "start": [0.5, 0.3], "goal": [3.5, 0.3]}


def _wall_clearance(robot: Any, positions: np.ndarray, box: Any) -> float:
    """Smallest distance (m) from any actuator to the box, less diameter / 2, by dense
    sampling with the checker's own point distance (not the step's segment distance)."""
    from larkit.check_obstacles import point_distance

    s = np.linspace(0.0, 1.0, 201)[None, :, None]
    a, b = positions[robot.edges[:, 0]][:, None, :], positions[robot.edges[:, 1]][:, None, :]
    return float(point_distance(a + s * (b - a), box).min()) - robot.limits.diameter / 2


def test_engine_in_a_scene_stops_at_the_wall_and_keeps_clear_of_it():
    from larkit.scene import scene_from_spec

    scene = scene_from_spec(WALL_SCENE)
    robot = get_robot("octahedron")
    engine = Engine(robot, scene=scene)
    np.testing.assert_allclose(engine.com()[:2], scene.start, atol=0.05)
    engine.set_goal(3.5, 0.3)
    worst, status, moved = math.inf, "", 0
    for _ in range(300):
        frame = engine.step()
        status = frame.status
        if not frame.moved:
            break
        moved += 1
        worst = min(worst, _wall_clearance(robot, frame.positions, scene.obstacles[0]))
    assert moved > 5 and status.startswith("infeasible"), status  # driven up to the wall, then held
    assert worst >= -1e-9  # every frame kept diameter / 2 from the wall (sampled, independent distance)
    assert worst < 0.3  # and it did come up close to it
    assert engine.com()[0] < 2.0


def test_api_scene_and_a_recording_in_a_scene_pass_check(tmp_path):
    from larkit.constraints.obstacles import Box
    from larkit.scene import scene_from_spec

    scene = scene_from_spec(WALL_SCENE)
    loop = LiveLoop(Engine(get_robot("octahedron"), scene=scene), 30.0, tmp_path / "rec").start()
    api = ApiServer(loop, "127.0.0.1", 0).start()
    try:
        c = Client(api.port)
        code, info = c.call("GET", "/api/scene")
        assert code == 200 and info["name"] == "wall" and info["terrain"]["type"] == "flat"
        (ob,) = info["obstacles"]
        lo, hi = Box((2.1, 0.3, 0.0), (0.2, 3.0, 2.0)).aabb()
        assert ob["type"] == "box" and (ob["vertices"], ob["faces"]) == (8, 6)
        np.testing.assert_allclose(ob["lo"], lo, atol=1e-12)
        np.testing.assert_allclose(ob["hi"], hi, atol=1e-12)
        assert c.post("/api/record/start")[0] == 200
        assert c.post("/api/goal", {"x": 3.5, "y": 0.3})[0] == 200
        poll(lambda: c.state()["status"].startswith("infeasible"), "the wall stops the robot")
        code, out = c.post("/api/record/stop")
        assert code == 200
        traj = load_trajectory(out["trajectory"])
        assert json.loads(traj.scene)["obstacles"][0]["type"] == "box"  # type: ignore[arg-type]
        report = check_trajectory(traj)
        assert report.ok and "obstacle" in {r.name for r in report.results}
        assert "obstacle" in c.state()["closest_constraint"] or c.state()["margin"] is not None
    finally:
        api.stop()
        loop.stop()


def test_ui_draws_the_scene_obstacles_in_viser(tmp_path):
    pytest.importorskip("viser")
    from larkit.live.ui import LiveUI
    from larkit.scene import get_scene

    scene = get_scene("cylinders")  # three cylinders on a 10 % slope
    loop = LiveLoop(Engine(get_robot("octahedron"), scene=scene), 30.0, tmp_path / "rec")
    ui = LiveUI(loop, "127.0.0.1", 0)
    try:
        assert set(ui.scene_nodes) == {f"/scene/obstacle_{i}" for i in range(len(scene.obstacles))}
        for i, o in enumerate(scene.obstacles):
            h = ui.scene_nodes[f"/scene/obstacle_{i}"]
            v, f = np.asarray(h.vertices, dtype=np.float64), np.asarray(h.faces)
            lo, hi = o.aabb()
            np.testing.assert_allclose(v[:, :2].min(axis=0), lo[:2], atol=1e-6)  # float32 in the scene
            np.testing.assert_allclose(v[:, :2].max(axis=0), hi[:2], atol=1e-6)
            assert v[:, 2].max() == pytest.approx(o.z_hi, abs=1e-6)
            # standing on the slope: its foot at the lowest ground under its rim
            assert v[:, 2].min() == pytest.approx(float(np.min(scene.terrain.height(v[:, :2]))), abs=1e-6)
            assert f.max() < len(v) and len(f) == 2 * 32 + 2 * 30  # side quads and two fanned caps
    finally:
        ui.stop()


def test_sampled_roll_hit_is_a_real_violation_and_misses_no_clear_roll():
    """The live engine's quick roll refusal against dense samples with the checker's own distance."""
    from larkit.check_obstacles import point_distance
    from larkit.constraints.obstacles import Box
    from larkit.live.engine import _sampled_roll_hit
    from larkit.locomotion.rolling import roll_until_supported, rotate_about_axis

    robot = get_robot("octahedron")
    pos = robot.positions.copy()
    pos[pos[:, 2] > 0.1, 0] += 0.7  # lean: the centre of mass leaves the support triangle
    roll = roll_until_supported(pos, robot.masses)
    assert roll.rolled
    rng = np.random.default_rng(7)
    s = np.linspace(0.0, 1.0, 101)[None, :, None]
    seen = {True: 0, False: 0}
    for _ in range(12):
        c = roll.positions.mean(axis=0) + rng.normal(scale=0.7, size=3)
        box = Box((float(c[0]), float(c[1]), float(c[2])), tuple(rng.uniform(0.1, 0.5, 3)), float(rng.uniform(0, 3)))
        hit = _sampled_roll_hit(robot, pos, roll, (box,))
        dense, p = math.inf, pos
        for angle, pivot in zip(roll.angles, roll.pivots, strict=True):
            for th in np.linspace(0.0, angle, 161):
                q = rotate_about_axis(p, pivot.point, pivot.axis, th)
                a, b = q[robot.edges[:, 0]][:, None, :], q[robot.edges[:, 1]][:, None, :]
                dense = min(dense, float(point_distance(a + s * (b - a), box).min()) - robot.limits.diameter / 2)
            p = rotate_about_axis(p, pivot.point, pivot.axis, angle)
        if hit is not None:
            # a refusal is a real violation (101 points an actuator overstate the distance by < 1 cm)
            assert dense < 0 and dense <= hit + 0.01
        else:
            assert dense > -0.05  # clear at 17 samples per rotation: at worst a graze between them
        seen[hit is None] += 1
    assert seen[True] and seen[False]  # both outcomes were exercised
