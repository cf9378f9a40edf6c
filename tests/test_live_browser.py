"""``larkit live`` in a real browser: headless Chromium over the DevTools pipe.

The Chromium driver is the viewer test's (``tests/test_viewer_browser.py``). The page is
viser's own client, served from the installed package by the live app on 127.0.0.1. The
test types a goal into the panel and clicks its button as a user would, then reads the
robot through the HTTP API, polling each condition with a generous deadline.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from larkit.check import check_trajectory
from larkit.live.api import ApiServer
from larkit.live.engine import Engine
from larkit.live.loop import LiveLoop
from larkit.robots import get_robot
from larkit.trajectory import load_trajectory
from test_viewer_browser import Browser, find_chromium

pytestmark = pytest.mark.browser
DEADLINE_S = float(os.environ.get("LARKIT_TEST_DEADLINE_S", 120.0))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _poll(fn: Any, what: str, deadline_s: float = DEADLINE_S) -> Any:
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        v = fn()
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"not within {deadline_s} s: {what}")


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    exe = find_chromium()
    if exe is None:
        pytest.skip("no Chromium binary found (set $LARKIT_CHROMIUM or `apt-get install -y chromium`)")
    b = Browser(exe, tmp_path_factory.mktemp("chromium-profile"))
    yield b
    b.close()


@pytest.fixture
def live(tmp_path):
    from larkit.live.ui import LiveUI

    engine = Engine(get_robot("pyramid34"))
    loop = LiveLoop(engine, 30.0, tmp_path / "rec")
    ui = LiveUI(loop, "127.0.0.1", _free_port())
    api = ApiServer(loop, "127.0.0.1", 0)
    loop.start()
    api.start()
    yield ui, f"http://127.0.0.1:{api.port}"
    api.stop()
    loop.stop()
    ui.stop()


def _state(api: str) -> dict[str, Any]:
    with urllib.request.urlopen(api + "/api/state", timeout=30) as r:
        return json.loads(r.read())


def _set_number(b: Browser, label: str, value: float, handle: Any) -> None:
    """Type ``value`` into the panel's number input labelled ``label`` (select all, type,
    Enter), then wait until the server's ``handle`` holds it.

    The wait is what keeps the page's messages apart: viser's panel sends every input's
    updates through one sender throttled to 50 ms that keeps only the latest pending
    message, so a value followed within the window by another input's message (a second
    value, a click) never reaches the server. A message the server has is no longer pending.
    """
    found = b.js(f"""(() => {{
        const lab = Array.from(document.querySelectorAll('label')).find(l => l.textContent === {json.dumps(label)});
        if (!lab) return false;
        let input = document.getElementById(lab.htmlFor);
        if (!input || input.tagName !== 'INPUT')  // a slider: its number box in the same row
            input = lab.closest('p').parentElement.parentElement.querySelector('input:not([type=hidden])');
        if (!input) return false;
        input.focus(); input.select(); return true; }})()""")
    assert found, f"no input labelled {label!r}"
    b.send("Input.insertText", {"text": f"{value:.3f}"})
    for kind in ("keyDown", "keyUp"):
        b.send("Input.dispatchKeyEvent", {"type": kind, "key": "Enter", "code": "Enter", "windowsVirtualKeyCode": 13})
    b.js("document.activeElement.blur()")  # a slider's number box commits on blur
    _poll(lambda: abs(float(handle.value) - value) < 1e-9, f"the value typed into {label!r} reaches the server")


def _select(b: Browser, label: str, option: str) -> None:
    """Open the panel's dropdown ``label`` and click its entry ``option``."""
    ok = b.js(f"""(() => {{
        const lab = Array.from(document.querySelectorAll('label')).find(l => l.textContent === {json.dumps(label)});
        const el = lab && document.getElementById(lab.htmlFor);
        if (!el) return false;
        el.click(); return true; }})()""")
    assert ok, f"no dropdown {label!r}"
    _poll(
        lambda: b.js(f"""(() => {{
            const want = {json.dumps(option)};
            const o = Array.from(document.querySelectorAll('[role=option]')).find(o => o.textContent === want);
            if (!o) return false;
            o.click(); return true; }})()"""),
        f"the entry {option!r} of {label!r}",
    )


def _click_button(b: Browser, text: str) -> None:
    """Click the panel button ``text`` (the element's own click: the panel's readouts
    change height as they update, so a click at coordinates read a moment earlier can miss)."""
    ok = b.js(f"""(() => {{
        const want = {json.dumps(text)};
        const el = Array.from(document.querySelectorAll('button')).find(x => x.textContent.trim() === want);
        if (!el) return false;
        el.click(); return true; }})()""")
    assert ok, f"no button {text!r}"


def test_page_loads_offline_goal_drives_the_com_and_a_recording_passes_check(browser, live, tmp_path):
    ui, api = live
    b = browser
    url = f"http://127.0.0.1:{ui.port}/"
    b.open_page(url)
    _poll(lambda: b.js("document.body.innerText.includes('go to goal')"), "the control panel is drawn")
    _poll(lambda: len(ui.server.get_clients()) == 1, "the tab's websocket is connected")

    # Drive: type a goal 0.6 m along +x, 0.3 m along +y, press the button.
    s0 = _state(api)
    goal = np.round(np.array(s0["com"][:2]) + np.array([0.6, 0.3]), 3)
    _set_number(b, "goal x (m)", goal[0], ui._goal_x)
    _set_number(b, "goal y (m)", goal[1], ui._goal_y)
    _click_button(b, "record start / stop")
    _poll(lambda: _state(api)["recording"], "the record button starts a recording")
    _click_button(b, "go to goal")
    _poll(lambda: np.allclose(_state(api)["goal"], goal, atol=1e-9), "the goal typed in the page reaches the loop")
    d0 = float(np.hypot(*(np.array(s0["com"][:2]) - goal)))
    _poll(lambda: _state(api)["com_error"] < 0.5 * d0, "the centre of mass covers half the way to the goal")
    s1 = _state(api)
    assert np.hypot(*(np.array(s1["com"][:2]) - goal)) < 0.5 * d0
    _click_button(b, "record start / stop")
    _poll(lambda: _state(api)["recording"] is None, "the record button stops the recording")
    rec = sorted((tmp_path / "rec").glob("live-*/trajectory.npz"))
    assert len(rec) == 1
    traj = load_trajectory(rec[0])
    assert traj.n_frames > 5 and check_trajectory(traj).ok

    # A second tab sees the same robot; closing every tab leaves the server stepping.
    second = b.send("Target.createTarget", {"url": url}, browser=True)["targetId"]
    _poll(lambda: len(ui.server.get_clients()) == 2, "a second tab connects")
    b.send("Target.closeTarget", {"targetId": second}, browser=True)

    # The page ran without a JS exception and asked for nothing outside 127.0.0.1.
    assert not [e for e in b.events if e.get("method") == "Runtime.exceptionThrown"]
    urls = [e["params"]["request"]["url"] for e in b.events if e.get("method") == "Network.requestWillBeSent"]
    # (viser opens its websocket from a worker, whose traffic this page session does not
    # see; the server's client count above shows that connection came to 127.0.0.1.)
    assert urls and urls[0] == url, urls[:3]
    outside = [u for u in urls if not (u.split("//", 1)[-1].startswith(f"127.0.0.1:{ui.port}") or u.startswith("data:")
               or u.startswith("blob:"))]  # fmt: skip
    assert not outside, outside

    keep = os.environ.get("LARKIT_KEEP_SCREENSHOTS")
    if keep:  # the README's picture: LARKIT_KEEP_SCREENSHOTS=docs/img pytest tests/test_live_browser.py
        Path(keep).mkdir(parents=True, exist_ok=True)
        # Dismiss viser's "software WebGL" notice (headless Chromium renders in software).
        b.js("document.querySelectorAll('.mantine-Notification-closeButton').forEach(x => x.click())")
        b.js("new Promise(r => setTimeout(r, 500))")
        b.screenshot(Path(keep) / "live.png")
        shutil.copy(rec[0], Path(keep) / "live-trajectory.npz")

    b.open_page("about:blank")
    _poll(lambda: len(ui.server.get_clients()) == 0, "every tab disconnected")
    n = _state(api)["steps"]
    _poll(lambda: _state(api)["steps"] > n + 3, "the loop keeps stepping with no browser")


@pytest.mark.slow  # ~30 s on a loaded machine; the default run keeps the drive test above
def test_actuator_and_morph_modes_from_the_page(browser, live):
    ui, api = live
    b = browser
    b.open_page(f"http://127.0.0.1:{ui.port}/")
    _poll(lambda: b.js("document.body.innerText.includes('command length')"), "the control panel is drawn")
    robot = ui.engine.robot

    # Actuator: the highest actuator, 10 cm longer, chosen and commanded in the page.
    pos = np.array(_state(api)["positions"])
    k = int(np.argmax(pos[robot.edges].mean(axis=1)[:, 2]))
    target = round(float(np.linalg.norm(pos[robot.edges[k, 0]] - pos[robot.edges[k, 1]])) + 0.1, 2)
    _select(b, "mode", "actuator")
    _poll(lambda: _state(api)["mode"] == "actuator", "the mode chosen in the page reaches the loop")
    _set_number(b, "actuator", k, ui._act)
    _set_number(b, "length (m)", target, ui._len)
    _click_button(b, "command length")
    _poll(lambda: _state(api)["status"] == "at length", f"actuator {k} reaches {target} m")
    p = np.array(_state(api)["positions"])
    assert abs(float(np.linalg.norm(p[robot.edges[k, 0]] - p[robot.edges[k, 1]])) - target) <= 1e-6

    # Morph: choosing the mode places the cube over the robot; the descent lowers the energy.
    _select(b, "mode", "morph")
    first = _poll(lambda: _state(api)["energy"], "a morph step")
    _poll(lambda: _state(api)["energy"] < 0.9 * first, "the morph energy falls by 10 %")
    assert not [e for e in b.events if e.get("method") == "Runtime.exceptionThrown"]
