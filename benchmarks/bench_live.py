"""The live control loop: achieved rate, step time, and latency from a goal change to the
first commanded step (issue 18.7), for pyramid34 and a ~1k-actuator octet lattice.

Usage::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_live.py [--goals N] [--rate HZ] [--rate-1k HZ] [--no-ui]

Each robot is driven by ``N`` goal changes, alternating 0.3 m either side of its start
along x, each sent once the previous one has produced its first step. The latency is what
the loop measures itself (``goal_latency_ms`` of ``GET /api/state``): from the moment the
goal command returns to the end of the first step that moves the robot after it. It is
at most one period of waiting plus one step. With the UI the viser scene is updated from
the loop thread after every step, as in ``larkit live`` (no browser is connected); each
robot is measured with and without it, one after the other in the same run. Figures are
medians (and the 90th percentile where it says so) over the row; the rate is the loop's
achieved steps per second of wall time over the whole row (steps / elapsed).
"""

from __future__ import annotations

import argparse
import socket
import tempfile
import time

import numpy as np

from larkit.live.engine import Engine
from larkit.live.loop import LiveLoop
from larkit.robots import get_robot

ROBOTS = ("pyramid34", "octet-3x3x4")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def measure(name: str, goals: int, rate: float, ui: bool) -> dict[str, float]:
    robot = get_robot(name)
    engine = Engine(robot)
    with tempfile.TemporaryDirectory() as tmp:
        loop = LiveLoop(engine, rate, tmp)
        view = None
        if ui:
            from larkit.live.ui import LiveUI

            view = LiveUI(loop, "127.0.0.1", _free_port())
        loop.start()
        start = engine.com()[:2].copy()
        latencies, steps_ms = [], []
        t_first, n_first = time.perf_counter(), loop.state(positions=False)["steps"]
        try:
            for g in range(goals):
                x = start[0] + (0.3 if g % 2 == 0 else -0.3)
                before = loop.state(positions=False)["goal_latency_ms"]
                loop.command("goal", lambda x=x: engine.set_goal(x, start[1]), {})
                deadline = time.monotonic() + 120
                while time.monotonic() < deadline:
                    loop.wait_step(1.0)
                    s = loop.state(positions=False)
                    if s["goal_latency_ms"] is not None and s["goal_latency_ms"] != before:
                        break
                latencies.append(s["goal_latency_ms"])
                for _ in range(5):  # a few steps of driving toward it
                    loop.wait_step(1.0)
                    s = loop.state(positions=False)
                    steps_ms.append(s["step_time_ms"])
            rate_hz = (loop.state(positions=False)["steps"] - n_first) / (time.perf_counter() - t_first)
        finally:
            loop.stop()
            if view is not None:
                view.stop()
    return {
        "robot": name,
        "actuators": robot.n_edges,
        "target_hz": rate,
        "rate_hz": rate_hz,
        "step_ms": float(np.median(steps_ms)),
        "latency_ms": float(np.median(latencies)),
        "latency_p90_ms": float(np.percentile(latencies, 90)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--goals", type=int, default=20)
    ap.add_argument("--rate", type=float, default=30.0)
    ap.add_argument("--rate-1k", type=float, default=None, help="another target rate for the 1k lattice")
    ap.add_argument("--no-ui", action="store_true", help="only the loop alone, without the viser scene")
    args = ap.parse_args()
    print(f"live loop, {args.goals} goal changes per row; the UI column says whether the viser scene is updated")
    print(
        f"{'robot':<14} {'actuators':>9} {'UI':>4} {'target Hz':>9} {'rate Hz':>8} {'step ms':>8} "
        f"{'latency ms':>11} {'p90 ms':>8}"
    )
    rows = [(name, args.rate) for name in ROBOTS]
    if args.rate_1k is not None:
        rows.append((ROBOTS[1], args.rate_1k))
    for name, rate in rows:
        for ui in (False,) if args.no_ui else (True, False):
            r = measure(name, args.goals, rate, ui)
            print(f"{r['robot']:<14} {r['actuators']:>9} {'yes' if ui else 'no':>4} {rate:>9g} {r['rate_hz']:>8.1f} "
                  f"{r['step_ms']:>8.2f} {r['latency_ms']:>11.1f} {r['latency_p90_ms']:>8.1f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
