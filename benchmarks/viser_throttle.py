"""How often a value typed into the live page is lost when the next action follows at once.

viser's panel (``client/src/ControlPanel/Generated.tsx`` in the installed package) sends every
input's updates through one sender throttled to 50 ms that keeps only the latest pending
message: a value followed within the window by another input's message never reaches the
server. This script types a goal (x, then y) into ``larkit live``'s panel and clicks a
button, ``--trials`` times each way, in headless Chromium, and prints how many goals the
server got whole:

- ``back to back``: the three actions as fast as the DevTools pipe carries them;
- ``wait for server``: each value waited for on the server before the next action (what
  ``tests/test_live_browser.py`` does).

    .venv/bin/python benchmarks/viser_throttle.py --trials 20

Needs Chromium (``apt-get install -y chromium`` or ``$LARKIT_CHROMIUM``). When a viser
release sends every message, the first row reads like the second and docs/live.md's limit
can go.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=20)
    args = ap.parse_args()

    import viser

    from larkit.live.engine import Engine
    from larkit.live.loop import LiveLoop
    from larkit.live.ui import LiveUI
    from larkit.robots import get_robot
    from test_live_browser import _click_button, _free_port, _poll, _set_number
    from test_viewer_browser import Browser, find_chromium

    exe = find_chromium()
    if exe is None:
        print("no Chromium found: apt-get install -y chromium, or set $LARKIT_CHROMIUM", file=sys.stderr)
        return 2
    tmp = Path(tempfile.mkdtemp(prefix="viser-throttle-"))
    b = Browser(exe, tmp / "profile")
    loop = LiveLoop(Engine(get_robot("pyramid34")), 30.0, tmp / "rec")
    ui = LiveUI(loop, "127.0.0.1", _free_port())
    loop.start()
    rows = []
    try:
        b.open_page(f"http://127.0.0.1:{ui.port}/")
        _poll(lambda: b.js("document.body.innerText.includes('go to goal')"), "the control panel is drawn")
        _poll(lambda: len(ui.server.get_clients()) == 1, "the tab's websocket is connected")

        class NoWait:  # a handle whose value is always "there": _set_number returns at once
            def __init__(self, v: float) -> None:
                self.value = v

        n = 0
        for way in ("back to back", "wait for server"):
            whole, spans = 0, []
            for _ in range(args.trials):
                n += 1
                x, y = round(1.0 + 0.01 * n, 3), round(2.0 + 0.01 * n, 3)
                hx, hy = (NoWait(x), NoWait(y)) if way == "back to back" else (ui._goal_x, ui._goal_y)
                t0 = time.monotonic()
                _set_number(b, "goal x (m)", x, hx)
                _set_number(b, "goal y (m)", y, hy)
                _click_button(b, "pause / resume")
                spans.append(time.monotonic() - t0)
                time.sleep(0.5)  # let any throttled message out before reading the server
                whole += bool(np.allclose((float(ui._goal_x.value), float(ui._goal_y.value)), (x, y), atol=1e-9))
            rows.append((way, whole, args.trials, float(np.median(spans)) * 1e3))
    finally:
        loop.stop()
        ui.stop()
        b.close()

    print(f"viser {viser.__version__}, {args.trials} trials each: type goal x, type goal y, click a button")
    print(f"| {'actions':<16} | goals the server got whole | median time for the three actions |")
    print(f"|{'-' * 18}|----------------------------|-----------------------------------|")
    for way, whole, trials, ms in rows:
        print(f"| {way:<16} | {whole:>3} of {trials:<21} | {ms:>10.0f} ms{'':<22} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
