"""The HTML viewer in a real browser: headless Chromium driven over the DevTools protocol.

Chromium is started with ``--remote-debugging-pipe``: DevTools messages are NUL-terminated
JSON on file descriptors 3 (to the browser) and 4 (from it), so no websocket library and
no network port are needed. The test skips, saying why, when no Chromium binary exists.
"""

from __future__ import annotations

import base64
import io
import json
import os
import select
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from larkit.outputs import render
from larkit.outputs._synthetic import synthetic_trajectory
from larkit.outputs.html import read_viewer_data

pytestmark = pytest.mark.browser

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
WINDOW = (1000, 700)


def find_chromium() -> str | None:
    env = os.environ.get("LARKIT_CHROMIUM")
    if env:
        return env if Path(env).exists() else None
    return next((p for p in map(shutil.which, CHROMIUM_NAMES) if p), None)


class Browser:
    """Headless Chromium with one page, spoken to over the DevTools pipe."""

    def __init__(self, exe: str, profile: Path) -> None:
        to_r, self._to_w = os.pipe()  # we write commands, the browser reads fd 3
        self._from_r, from_w = os.pipe()  # the browser writes fd 4, we read

        def wire_fds() -> None:  # runs in the child before exec
            os.dup2(to_r, 3)
            os.dup2(from_w, 4)

        args = [
            exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--disable-extensions", "--disable-default-apps", "--mute-audio", "--hide-scrollbars",
            f"--user-data-dir={profile}", f"--window-size={WINDOW[0]},{WINDOW[1]}",
            "--remote-debugging-pipe", "about:blank",
        ]  # fmt: skip
        self.proc = subprocess.Popen(
            args,
            preexec_fn=wire_fds,
            pass_fds=(3, 4),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        os.close(to_r)
        os.close(from_w)
        self._buf = b""
        self._next_id = 0
        self.events: list[dict[str, Any]] = []
        self.session: str | None = None
        self.target: str | None = None

    def _read_message(self, deadline: float) -> dict[str, Any]:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("no answer from Chromium over the DevTools pipe")
            ready, _, _ = select.select([self._from_r], [], [], left)
            if ready:
                chunk = os.read(self._from_r, 1 << 20)
                if not chunk:
                    err = self.proc.stderr.read().decode(errors="replace")[-2000:] if self.proc.stderr else ""
                    raise RuntimeError(f"Chromium closed the DevTools pipe: {err}")
                self._buf += chunk
        raw, self._buf = self._buf.split(b"\0", 1)
        return json.loads(raw)

    def send(self, method: str, params: dict | None = None, *, timeout: float = 30.0, browser: bool = False) -> Any:
        self._next_id += 1
        msg: dict[str, Any] = {"id": self._next_id, "method": method, "params": params or {}}
        if self.session and not browser:
            msg["sessionId"] = self.session
        os.write(self._to_w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            reply = self._read_message(deadline)
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_event(self, method: str, timeout: float = 30.0) -> dict[str, Any]:
        deadline = time.monotonic() + timeout
        for i, ev in enumerate(self.events):
            if ev.get("method") == method:
                return self.events.pop(i)
        while True:
            ev = self._read_message(deadline)
            if ev.get("method") == method:
                return ev
            self.events.append(ev)

    def open_page(self, url: str) -> None:
        """Open ``url`` in a fresh tab (closing the previous one) and wait for its load event."""
        if self.target:
            self.send("Target.closeTarget", {"targetId": self.target}, browser=True)
        self.events.clear()
        self.target = target = self.send("Target.createTarget", {"url": "about:blank"}, browser=True)["targetId"]
        self.session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True}, browser=True)[
            "sessionId"
        ]
        for domain in ("Page", "Runtime", "Network"):
            self.send(f"{domain}.enable")
        self.send(
            "Emulation.setDeviceMetricsOverride",
            {"width": WINDOW[0], "height": WINDOW[1], "deviceScaleFactor": 1, "mobile": False},
        )
        self.send("Page.navigate", {"url": url})
        self.wait_event("Page.loadEventFired")

    def js(self, expression: str) -> Any:
        res = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True, "awaitPromise": True})
        if "exceptionDetails" in res:
            raise AssertionError(f"JS error in {expression!r}: {res['exceptionDetails']}")
        return res["result"].get("value")

    def mouse(self, kind: str, x: float, y: float, **extra: Any) -> None:
        self.send("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y, "button": "left", **extra})

    def drag(self, x0: float, y0: float, x1: float, y1: float, steps: int = 8) -> None:
        self.mouse("mouseMoved", x0, y0)
        self.mouse("mousePressed", x0, y0, clickCount=1, buttons=1)
        for s in range(1, steps + 1):
            f = s / steps
            self.mouse("mouseMoved", x0 + f * (x1 - x0), y0 + f * (y1 - y0), buttons=1)
        self.mouse("mouseReleased", x1, y1, clickCount=1)

    def click(self, x: float, y: float) -> None:
        self.mouse("mousePressed", x, y, clickCount=1, buttons=1)
        self.mouse("mouseReleased", x, y, clickCount=1)

    def screenshot(self, path: Path) -> np.ndarray:
        png = base64.b64decode(self.send("Page.captureScreenshot", {"format": "png"})["data"])
        path.write_bytes(png)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))

    def close(self) -> None:
        try:
            self.send("Browser.close", browser=True, timeout=5)
        except Exception:  # the browser may already be gone; kill it below either way
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for fd in (self._to_w, self._from_r):
            os.close(fd)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    exe = find_chromium()
    if exe is None:
        pytest.skip(
            "no Chromium binary found (looked for $LARKIT_CHROMIUM, then "
            + ", ".join(CHROMIUM_NAMES)
            + " on PATH); install it with `apt-get install -y chromium`"
        )
    b = Browser(exe, tmp_path_factory.mktemp("chromium-profile"))
    yield b
    b.close()


def _rect(b: Browser, selector: str) -> dict[str, float]:
    return b.js(f"(() => {{ const r = document.querySelector('{selector}').getBoundingClientRect(); "
                "return {x: r.x, y: r.y, w: r.width, h: r.height}; })()")  # fmt: skip


def _canvas_pixels(shot: np.ndarray, r: dict[str, float]) -> np.ndarray:
    return shot[int(r["y"]) : int(r["y"] + r["h"]), int(r["x"]) : int(r["x"] + r["w"])]


@pytest.mark.parametrize("task", ["locomotion", "morph"])
def test_viewer_draws_and_slider_moves_the_frame(browser, tmp_path, task):
    tr = synthetic_trajectory(task, n_frames=40)
    page = render(tr, tmp_path / f"{task}.html", color="length")
    browser.open_page(page.resolve().as_uri())
    b = browser
    # The page ran without an exception and fetched nothing beyond itself (offline by construction).
    assert not [e for e in b.events if e.get("method") == "Runtime.exceptionThrown"]
    requests = [e["params"]["request"]["url"] for e in b.events if e.get("method") == "Network.requestWillBeSent"]
    assert all(u.startswith("file://") and u.endswith(f"{task}.html") for u in requests), requests

    assert b.js("document.querySelector('canvas#view') !== null")
    canvas = _rect(b, "canvas#view")
    assert canvas["w"] > 400 and canvas["h"] > 300
    assert b.js("window.larkitViewer.drawnFrame") == 0
    shot0 = b.screenshot(tmp_path / f"{task}-frame0.png")
    pix = _canvas_pixels(shot0, canvas).astype(float)
    assert pix.std() > 10, "the canvas looks blank"
    # Actuators are drawn in colour-map colours, not only the grey background and grid.
    saturation = pix.max(axis=2) - pix.min(axis=2)
    assert (saturation > 60).sum() > 300

    # The embedded data is the trajectory's.
    data = b.js("window.larkitViewer.data")
    assert data == read_viewer_data(page)
    np.testing.assert_allclose(np.array(data["positions"]).reshape(40, -1, 3), tr["positions"], atol=5e-7)

    # Drag the slider thumb from the left end to the right end with real mouse events.
    hash0 = b.js("window.larkitViewer.canvasHash()")
    s = _rect(b, "#frame")
    y = s["y"] + s["h"] / 2
    b.drag(s["x"] + 2, y, s["x"] + s["w"] + 20, y)
    assert b.js("window.larkitViewer.drawnFrame") == 39
    assert b.js("document.getElementById('frame').value") == "39"
    hash_end = b.js("window.larkitViewer.canvasHash()")
    assert hash_end != hash0
    shot_end = b.screenshot(tmp_path / f"{task}-frame-last.png")
    assert np.abs(_canvas_pixels(shot_end, canvas).astype(int) - _canvas_pixels(shot0, canvas)).sum() > 0

    # The API: setFrame returns the frame drawn; the same frame gives the same picture.
    assert b.js("window.larkitViewer.setFrame(0)") == 0
    assert b.js("window.larkitViewer.canvasHash()") == hash0
    assert b.js("window.larkitViewer.setFrame(1e9)") == 39

    # Rotating by dragging on the canvas changes the picture of the same frame.
    b.js("window.larkitViewer.setFrame(10)")
    h10 = b.js("window.larkitViewer.canvasHash()")
    b.drag(canvas["x"] + 300, canvas["y"] + 300, canvas["x"] + 420, canvas["y"] + 260)
    assert b.js("window.larkitViewer.getFrame()") == 10
    assert b.js("window.larkitViewer.canvasHash()") != h10
    # Wheel zoom, then the colour switch.
    h_rot = b.js("window.larkitViewer.canvasHash()")
    b.send(
        "Input.dispatchMouseEvent",
        {"type": "mouseWheel", "x": canvas["x"] + 300, "y": canvas["y"] + 300, "deltaX": 0, "deltaY": -400},
    )
    assert b.js("window.larkitViewer.canvasHash()") != h_rot
    h_zoom = b.js("window.larkitViewer.canvasHash()")
    b.js("window.larkitViewer.setColor('rate')")
    assert b.js("document.getElementById('colorbar-label').textContent") == "actuator rate dL/dt (m/s)"
    assert b.js("window.larkitViewer.canvasHash()") != h_zoom

    # Play advances the frames in real time; pause stops them.
    b.js("window.larkitViewer.setFrame(0)")
    play = _rect(b, "#play")
    b.click(play["x"] + play["w"] / 2, play["y"] + play["h"] / 2)
    assert b.js("window.larkitViewer.isPlaying()")
    b.js("new Promise(r => setTimeout(r, 600))")
    b.click(play["x"] + play["w"] / 2, play["y"] + play["h"] / 2)
    assert not b.js("window.larkitViewer.isPlaying()")
    assert b.js("window.larkitViewer.getFrame()") > 0
    b.js("window.larkitViewer.setFrame(20); window.larkitViewer.setColor('length')")
    b.screenshot(tmp_path / f"{task}-viewer.png")
    keep = os.environ.get("LARKIT_KEEP_SCREENSHOTS")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        shutil.copy(tmp_path / f"{task}-viewer.png", Path(keep) / f"{task}-viewer.png")
        shutil.copy(tmp_path / f"{task}-frame0.png", Path(keep) / f"{task}-frame0.png")
    assert not [e for e in b.events if e.get("method") == "Runtime.exceptionThrown"]


def test_viewer_draws_the_scene(browser, tmp_path):
    """A planning scene in the page: the obstacles it reports match the scene, its ground is
    the terrain, and the obstacle pixels are where the obstacles project."""
    from larkit.scene import scene_from_spec
    from test_scene_draw import SPEC, scene_trajectory

    scene = scene_from_spec(SPEC)
    page = render(scene_trajectory(), tmp_path / "scene.html", color="length")
    b = browser
    b.open_page(page.resolve().as_uri())
    assert not [e for e in b.events if e.get("method") == "Runtime.exceptionThrown"]
    objs = b.js("window.larkitViewer.sceneObjects()")
    assert [o["type"] for o in objs] == ["box", "cylinder", "box"]
    for o, got in zip(scene.obstacles, objs, strict=True):
        lo, hi = o.aabb()
        np.testing.assert_allclose(got["lo"][:2], lo[:2], atol=1e-6)
        np.testing.assert_allclose(got["hi"], hi, atol=1e-6)
        if got["type"] == "box":
            np.testing.assert_allclose(got["lo"][2], lo[2], atol=1e-6)
            assert (got["vertices"], got["faces"]) == (8, 6)
    assert b.js("window.larkitViewer.drawnObstacleFaces") == sum(o["faces"] for o in objs)
    # the ground it draws is the slope (bilinear in a plane is exact, up to the 1 um rounding)
    xy = np.random.default_rng(3).uniform(-1.0, 3.0, (20, 2))
    got_z = [b.js(f"window.larkitViewer.groundZ({x}, {y})") for x, y in xy]
    np.testing.assert_allclose(got_z, scene.terrain.height(xy), atol=2e-6)

    # The obstacles' pixels: toggling them changes the picture only inside their projection.
    b.js("window.larkitViewer.setView(-0.9, 0.6, 0.8); window.larkitViewer.setFrame(10)")
    canvas = _rect(b, "canvas#view")
    b.js("window.larkitViewer.setObstacles(false)")
    assert b.js("window.larkitViewer.drawnObstacleFaces") == 0
    off = _canvas_pixels(b.screenshot(tmp_path / "no-obstacles.png"), canvas).astype(int)
    b.js("window.larkitViewer.setObstacles(true)")
    on = _canvas_pixels(b.screenshot(tmp_path / "obstacles.png"), canvas).astype(int)
    changed = np.abs(on - off).sum(axis=2) > 0
    assert changed.sum() > 500, "the obstacles drew (almost) nothing"
    allowed = np.zeros_like(changed)
    for o in b.js("window.larkitViewer.data.obstacles"):
        pr = np.array([b.js(f"window.larkitViewer.project({x}, {y}, {z})")[:2] for x, y, z in o["vertices"]])
        x0, y0 = np.floor(pr.min(axis=0) - 3).astype(int)
        x1, y1 = np.ceil(pr.max(axis=0) + 3).astype(int)
        allowed[max(y0, 0) : max(y1, 0), max(x0, 0) : max(x1, 0)] = True
    assert not (changed & ~allowed).any(), "pixels changed outside the obstacles' projection"
    keep = os.environ.get("LARKIT_KEEP_SCREENSHOTS")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        shutil.copy(tmp_path / "obstacles.png", Path(keep) / "scene-viewer.png")
