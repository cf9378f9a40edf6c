"""Trajectory writer cost (issue 14, item 7): total write time of a long run, flushed every second.

Run: ``.venv/bin/python benchmarks/bench_trajectory_writer.py [--frames 100000] [--per-flush 250]``.

A ``pyramid34`` trajectory (34 vertices, 108 actuators) of ``--frames`` frames is appended
frame by frame, with ``length_rates``, ``contacts`` and ``rolled`` as a locomotion run
records them, and flushed every ``--per-flush`` frames: one second of a real run (a
pyramid34 step takes about 3-4 ms, see benchmarks/README.md), so the flush pattern is the
one ``flush_every_s=1`` gives, without the benchmark lasting as long as the run. The clock
of ``flush_every_s`` is switched off (``inf``) so that both writers flush at the same frames.

Prints: frames, flushes, total append+flush time, the time of the final close, the
slowest single flush, and the file size. To compare with an older writer, run the same
script with ``PYTHONPATH`` pointing at that commit's ``src/`` (``git archive``), side by side.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from larkit.robots import get_robot
from larkit.trajectory import TrajectoryWriter, load_trajectory


def run(frames: int, per_flush: int, folder: Path) -> dict[str, float]:
    robot = get_robot("pyramid34")
    rng = np.random.default_rng(0)
    path = folder / "trajectory.npz"
    w = TrajectoryWriter(path, robot, task="locomotion", flush_every_s=float("inf"))
    pos = robot.positions.copy()
    rates = np.zeros(robot.n_edges)
    contacts = pos[:, 2] < 1e-6
    slowest = 0.0
    flushes = 0
    t0 = time.perf_counter()
    for k in range(frames):
        pos = pos + 1e-4 * rng.standard_normal(pos.shape)
        rates = 1e-3 * rng.standard_normal(robot.n_edges)
        w.append(0.01 * k, pos, length_rates=rates if k else None, contacts=contacts, rolled=False)
        if (k + 1) % per_flush == 0:
            f0 = time.perf_counter()
            w.flush()
            slowest = max(slowest, time.perf_counter() - f0)
            flushes += 1
    t_loop = time.perf_counter() - t0
    c0 = time.perf_counter()
    w.close()
    t_close = time.perf_counter() - c0
    back = load_trajectory(path)
    assert back.n_frames == frames and back.complete
    return {
        "flushes": flushes,
        "loop_s": t_loop,
        "close_s": t_close,
        "total_s": t_loop + t_close,
        "slowest_flush_s": slowest,
        "mb": path.stat().st_size / 1e6,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--per-flush", type=int, default=250)
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    rows = []
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as d:
            rows.append(run(args.frames, args.per_flush, Path(d)))
    med = {k: float(np.median([r[k] for r in rows])) for k in rows[0]}
    print(f"median of {len(rows)} run(s)")
    print("| frames | flushes | append+flush s | close s | total s | slowest flush s | file MB |")
    print("|---|---|---|---|---|---|---|")
    print(
        f"| {args.frames} | {med['flushes']:.0f} | {med['loop_s']:.2f} | {med['close_s']:.2f} | {med['total_s']:.2f} "
        f"| {med['slowest_flush_s']:.3f} | {med['mb']:.1f} |"
    )


if __name__ == "__main__":
    main()
