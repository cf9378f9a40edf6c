"""The browser side of ``larkit live``: a viser scene and control panel over a LiveLoop.

Every browser tab connects to the same :class:`viser.ViserServer`; the scene and the
panel are the server's shared ones, so all tabs see and drive the same robot. A UI thread
of its own pushes the latest robot to the scene after the loop's steps (at most
``max_fps`` times a second: a 1k-actuator scene is ~50 kB a frame), and the readouts at
a few Hz. Panel callbacks run
on viser's thread pool and call the loop's commands, which wait at most one step; a
refused command shows its one-line reason in the status line and changes nothing.

Actuators are coloured by length, from blue at ``min_length`` to red at ``max_length``.
The ground is a grid, or the terrain's height field as a mesh; a scene's obstacles are
meshes on it (:func:`obstacle_triangles`), named ``/scene/obstacle_I``.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import LarkitError
from ..kinematics import lengths
from .engine import MODES, Settings, TargetSpec
from .loop import LiveLoop

__all__ = ["LiveUI", "length_colors", "obstacle_triangles", "terrain_mesh"]

#: Readouts are redrawn at most this often (s): a markdown block per frame would flood slow tabs.
_READOUT_EVERY_S = 0.25


def length_colors(L: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """RGB in [0, 1], ``(m, 3)``: blue at ``lo``, through green, to red at ``hi`` (m)."""
    f = np.clip((np.asarray(L, dtype=np.float64) - lo) / max(hi - lo, 1e-12), 0.0, 1.0)[:, None]
    blue, green, red = np.array([0.15, 0.35, 0.95]), np.array([0.2, 0.75, 0.3]), np.array([0.95, 0.2, 0.15])
    return np.where(f < 0.5, blue + (green - blue) * (2 * f), green + (red - green) * (2 * f - 1))


def terrain_mesh(terrain: Any, centre: np.ndarray, half: float, k: int = 81) -> tuple[np.ndarray, np.ndarray]:
    """A ``k x k`` height-field mesh of ``terrain`` over the square of half-side ``half``
    (m) around ``centre`` ``(2,)``: vertices ``(k*k, 3)`` and triangles ``(2(k-1)^2, 3)``."""
    xs = np.linspace(centre[0] - half, centre[0] + half, k)
    ys = np.linspace(centre[1] - half, centre[1] + half, k)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    xy = np.c_[X.ravel(), Y.ravel()]
    v = np.c_[xy, terrain.height(xy)]
    i = (np.arange(k - 1)[:, None] * k + np.arange(k - 1)[None, :]).ravel()
    f = np.r_[np.c_[i, i + k, i + 1], np.c_[i + 1, i + k, i + k + 1]]
    return v, f


def obstacle_triangles(mesh: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """An obstacle mesh (:func:`larkit.outputs.scene_mesh.obstacle_meshes`) as triangles:
    vertices ``(k, 3)`` (m) and each polygon face fanned from its first vertex ``(t, 3)``."""
    tris = [(f[0], f[i], f[i + 1]) for f in mesh["faces"] for i in range(1, len(f) - 1)]
    return np.asarray(mesh["vertices"], dtype=np.float64), np.asarray(tris, dtype=np.int64)


def _yaw(wxyz: np.ndarray) -> float:
    w, x, y, z = (float(v) for v in wxyz)
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


class LiveUI:
    """The viser app of a live loop.

    Parameters
    ----------
    loop : LiveLoop
    host, port : str, int
        Where viser serves the page and its websocket.
    max_fps : float
        Scene updates per second at most.
    """

    def __init__(self, loop: LiveLoop, host: str = "127.0.0.1", port: int = 8080, max_fps: float = 30.0) -> None:
        import viser

        self.loop = loop
        self.engine = e = loop.engine
        self.server = viser.ViserServer(host=host, port=port, label=f"larkit live: {e.robot.name}", verbose=False)
        self.port = int(self.server.get_port())
        self._min_dt = 1.0 / max_fps
        self._last_readout = -math.inf
        lim = e.robot.limits
        self._lo, self._hi = lim.min_length, lim.max_length
        s = self.server.scene
        s.set_up_direction("+z")
        span = float(np.linalg.norm(np.ptp(e.positions, axis=0)))
        c = e.com()
        if e.terrain is None:
            s.add_grid("/ground", width=20 * span, height=20 * span, cell_size=span / 4, position=(c[0], c[1], 0.0))
        else:
            centre, half = c[:2], 10 * span
            if e.scene is not None and e.scene.goal is not None:  # the ground reaches past the goal
                centre = 0.5 * (c[:2] + e.scene.goal)
                half = max(half, float(np.max(np.abs(e.scene.goal - c[:2]))) / 2 + 3 * span)
            v, f = terrain_mesh(e.terrain, centre, half)
            s.add_mesh_simple("/ground", v.astype(np.float32), f.astype(np.uint32), color=(200, 200, 190))
        #: What the page shows of the scene: node name -> the mesh handle.
        self.scene_nodes: dict[str, Any] = {}
        for mesh in e.scene_meshes():
            v, f = obstacle_triangles(mesh)
            name = f"/scene/obstacle_{mesh['index']}"
            self.scene_nodes[name] = s.add_mesh_simple(
                name, v.astype(np.float32), f.astype(np.uint32), color=(125, 128, 145), opacity=0.75, side="double"
            )
        self._robot = s.add_line_segments(
            "/robot/actuators", self._segments(), self._colors(), thickness=max(lim.diameter, span / 150)
        )
        self._joints = s.add_point_cloud(
            "/robot/joints", e.positions.astype(np.float32), colors=(40, 40, 40), point_size=span / 60
        )
        self._com = s.add_icosphere("/com", radius=span / 40, color=(230, 160, 20), position=tuple(c))
        self._goal = s.add_transform_controls(
            "/goal", scale=span / 3, disable_rotations=True, active_axes=(True, True, False), position=(c[0], c[1], 0)
        )
        s.add_icosphere("/goal/marker", radius=span / 30, color=(220, 30, 30))
        self._target_ctl = s.add_transform_controls(
            "/target", scale=span / 3, active_axes=(True, True, False), position=(c[0], c[1], 0), visible=False
        )
        self._target_cloud: Any = None
        self._shown_target: np.ndarray | None = None
        self._shown_goal = (float(e.goal[0]), float(e.goal[1]))
        self._build_panel()
        self._goal.on_update(self._on_goal_drag)
        self._target_ctl.on_update(self._on_target_drag)
        self._closing = threading.Event()
        self._drawer = threading.Thread(target=self._draw_loop, name="larkit-live-ui", daemon=True)
        self._drawer.start()
        cam_from = c + np.array([0.9 * span, -1.2 * span, 0.8 * span])

        @self.server.on_client_connect
        def _(client: Any) -> None:
            client.camera.position = tuple(cam_from)
            client.camera.look_at = tuple(c)

    # ---- drawing ----
    def _segments(self) -> np.ndarray:
        p = self.engine.positions
        return p[self.engine.robot.edges].astype(np.float32)

    def _colors(self) -> np.ndarray:
        e = self.engine
        col = length_colors(lengths(e.positions, e.robot.edges), self._lo, self._hi)
        return np.repeat(col[:, None, :], 2, axis=1).astype(np.float32)

    def _draw_loop(self) -> None:
        """Push the latest robot to the scene, at most ``max_fps`` times a second, on this
        UI thread: serialising a 1k-actuator scene does not lengthen the control loop's
        iterations (beyond sharing the interpreter), and a slow scene skips frames."""
        loop, e = self.loop, self.engine
        drawn_time = None
        while not self._closing.is_set():
            loop.wait_step(0.5)
            t0 = time.monotonic()
            with loop.lock:
                moved = e.time != drawn_time
                drawn_time = e.time
                pos, edges = e.positions.copy(), e.robot.edges
                com, goal, target = e.com(), (float(e.goal[0]), float(e.goal[1])), e.target_points
            if moved:
                seg = pos[edges].astype(np.float32)
                col = np.repeat(length_colors(lengths(pos, edges), self._lo, self._hi)[:, None, :], 2, axis=1)
                with self.server.atomic():
                    self._robot.points = seg
                    self._robot.colors = col.astype(np.float32)
                    self._joints.points = pos.astype(np.float32)
                    self._com.position = tuple(com)
            if target is not self._shown_target:
                self.show_target()
            if goal != self._shown_goal:  # a goal from the API (or another tab) moves the marker
                self._shown_goal = goal
                self._goal.position = (goal[0], goal[1], 0.0)
            if t0 - self._last_readout >= _READOUT_EVERY_S:
                self._last_readout = t0
                self._readout.content = self._readout_text(loop.state(positions=False))
            self._closing.wait(max(0.0, self._min_dt - (time.monotonic() - t0)))

    @staticmethod
    def _readout_text(st: dict[str, Any]) -> str:
        def num(v: Any, fmt: str) -> str:
            return "–" if v is None else format(v, fmt)

        lines = [
            f"**{st['mode']}**{' (paused)' if st['paused'] else ''}: {st['status']}",
            f"step {num(st['step_time_ms'], '.1f')} ms, loop {num(st['loop_rate_hz'], '.0f')} Hz, "
            f"t = {st['time']:.1f} s",
            f"closest: {st['closest_constraint']}, margin {num(st['margin'], '.3g')}",
            f"CoM error {num(st['com_error'], '.3f')} m, rolls {st['rolls']}, sigma_min {num(st['sigma_min'], '.3g')}",
        ]
        # A fixed number of lines, so the panel below does not jump as the readouts change.
        lines.append(f"morph energy {num(st.get('energy'), '.4g')}")
        lines.append(f"recording to {st['recording']}" if st["recording"] else "not recording")
        return "  \n".join(lines)

    # ---- panel ----
    def _try(self, name: str, fn: Callable[[], Any], args: dict[str, Any]) -> None:
        try:
            self.loop.command(name, fn, args)
            self._message.content = ""
        except LarkitError as exc:
            self._message.content = f"refused: {exc}"

    def _build_panel(self) -> None:
        g, e = self.server.gui, self.engine
        self._readout = g.add_markdown(self._readout_text(self.loop.state(positions=False)))
        self._message = g.add_markdown("")
        mode = g.add_dropdown("mode", MODES, initial_value=e.mode)

        @mode.on_update
        def _(_: Any) -> None:
            self._try("mode", lambda: e.set_mode(mode.value), {"mode": mode.value})
            self._target_ctl.visible = mode.value == "morph"
            if mode.value == "morph" and self._target_cloud is None:
                c = e.com()  # the first target goes where the robot stands now
                self._target_ctl.position = (float(c[0]), float(c[1]), 0.0)
                self._apply_target()

        pause = g.add_button("pause / resume")

        @pause.on_click
        def _(_: Any) -> None:
            self.loop.resume() if self.loop.state(positions=False)["paused"] else self.loop.pause()

        with g.add_folder("drive"):
            c = e.com()
            self._goal_x = g.add_number("goal x (m)", round(float(c[0]), 3), step=0.05)
            self._goal_y = g.add_number("goal y (m)", round(float(c[1]), 3), step=0.05)
            go = g.add_button("go to goal")

            @go.on_click
            def _(_: Any) -> None:
                x, y = float(self._goal_x.value), float(self._goal_y.value)
                self._try("goal", lambda: e.set_goal(x, y), {"x": x, "y": y})
                self._goal.position = (x, y, 0.0)

            pad = g.add_vector2("velocity pad (m/s)", (0.0, 0.0), min=(-0.5, -0.5), max=(0.5, 0.5), step=0.05)

            @pad.on_update
            def _(_: Any) -> None:
                vx, vy = (float(v) for v in pad.value)
                self._try("velocity", lambda: e.set_velocity(vx, vy), {"vx": vx, "vy": vy})

        with g.add_folder("morph"):
            self._target_name = g.add_dropdown("target", ("cube", "L"), initial_value="cube")
            self._mesh = g.add_text("or mesh file", "")
            self._scale = g.add_slider("scale", 0.3, 2.0, 0.05, 1.0)
            apply = g.add_button("set target")
            apply.on_click(lambda _: self._apply_target())
            self._scale.on_update(lambda _: self._apply_target())

        with g.add_folder("actuator"):
            m = e.robot.n_edges
            lim = e.robot.limits
            self._act = g.add_number("actuator", 0, min=0, max=m - 1, step=1)
            self._len = g.add_slider("length (m)", lim.min_length, lim.max_length, 0.01, float(lim.min_length))
            cmd = g.add_button("command length")

            @cmd.on_click
            def _(_: Any) -> None:
                k, L = int(self._act.value), float(self._len.value)
                self._try("actuator", lambda: e.set_actuator(k, L), {"index": k, "length": L})

        with g.add_folder("cost, speed, recovery"):
            s = e.settings
            cost = g.add_dropdown("cost", ("formation", "min-rate", "sparse"), initial_value=s.cost)
            speed = g.add_slider("speed (m/s)", 0.02, 0.5, 0.01, s.speed)
            rec = g.add_checkbox("recovery", s.recovery)

            def settings(_: Any) -> None:
                cur = e.settings
                new = Settings(str(cost.value), float(speed.value), cur.dt, bool(rec.value))
                self._try(
                    "settings",
                    lambda: e.set_settings(new),
                    {"cost": new.cost, "speed": new.speed, "recovery": new.recovery},
                )

            for h in (cost, speed, rec):
                h.on_update(settings)

        record = g.add_button("record start / stop")

        @record.on_click
        def _(_: Any) -> None:
            try:
                if self.loop.state(positions=False)["recording"]:
                    self._message.content = f"saved {self.loop.record_stop()}"
                else:
                    self._message.content = f"recording to {self.loop.record_start()}"
            except LarkitError as exc:
                self._message.content = f"refused: {exc}"

    def _on_goal_drag(self, event: Any) -> None:
        if event.phase != "end":
            return
        x, y = (float(v) for v in self._goal.position[:2])
        self._try("goal", lambda: self.engine.set_goal(x, y), {"x": x, "y": y})
        self._goal_x.value, self._goal_y.value = round(x, 3), round(y, 3)  # type: ignore[misc]

    def _on_target_drag(self, event: Any) -> None:
        if event.phase == "end":
            self._apply_target()

    def _apply_target(self) -> None:
        e = self.engine
        name = self._mesh.value.strip() or self._target_name.value
        x, y = (float(v) for v in self._target_ctl.position[:2])
        spec = TargetSpec(name, (x, y), float(self._scale.value), math.degrees(_yaw(self._target_ctl.wxyz)))
        self._try(
            "target",
            lambda: e.set_target(spec),
            {"name": spec.name, "center": [x, y], "scale": spec.scale, "yaw_deg": spec.yaw_deg},
        )
        self.show_target()

    def show_target(self) -> None:
        """Draw the engine's current target points (after a change from the panel or the API)."""
        q = self._shown_target = self.engine.target_points
        if q is None:
            return
        span = float(np.linalg.norm(np.ptp(self.engine.positions, axis=0)))
        self._target_cloud = self.server.scene.add_point_cloud(
            "/target_points", q.astype(np.float32), colors=(120, 60, 200), point_size=span / 120
        )

    def stop(self) -> None:
        self._closing.set()
        self._drawer.join()
        self.server.stop()
