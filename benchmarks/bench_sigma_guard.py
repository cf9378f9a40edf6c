"""The sound guard's cost per step: pyramid34's S, guard off against guard on, side by side.

Runs ``STEPS`` controller steps of the formation S from the settled start, first without
the guard (``min_sigma=None``, the paper) and then with it (``TOL.sound_sigma``). Each step
is timed in one process, alternating off/on per repetition, and the medians are printed as
a table with their ratio. The SVDs of the guard (dense, 102 columns) are the added cost.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_sigma_guard.py
"""

from __future__ import annotations

import time

import numpy as np

from larkit.kinematics import centre_of_mass
from larkit.locomotion.controller import Controller, LocomotionOptions, place_robot
from larkit.locomotion.paths import resolve_path
from larkit.locomotion.recovery import RecoveryState
from larkit.robots import get_robot
from larkit.tolerances import TOL

STEPS = 40
REPEATS = 3


def run(min_sigma: float | None) -> list[float]:
    robot = get_robot("pyramid34")
    start = place_robot(robot, None)
    path = resolve_path("s-curve", centre_of_mass(start, robot.masses))
    ctl = Controller(robot, path, LocomotionOptions(cost="formation", min_sigma=min_sigma), None)
    pos, t, wp, rs = start, 0.0, 0, RecoveryState()
    times = []
    for _ in range(STEPS):
        t0 = time.perf_counter()
        rec, rs, _stop = ctl.step(pos, t, wp, rs)
        times.append(time.perf_counter() - t0)
        if rec is None:
            break
        pos, t = rec.positions, rec.time
        wp = ctl.next_waypoint(pos, wp)
    return times


def main() -> None:
    off: list[float] = []
    on: list[float] = []
    for _ in range(REPEATS):
        off += run(None)
        on += run(TOL.sound_sigma)
    m_off, m_on = float(np.median(off)) * 1e3, float(np.median(on)) * 1e3
    print(f"pyramid34 formation S, {STEPS} steps x {REPEATS} repeats, alternating")
    print(f"{'guard':<22} {'steps':>6} {'median ms':>10}")
    print(f"{'off (--min-sigma 0)':<22} {len(off):>6} {m_off:>10.2f}")
    print(f"{f'on ({TOL.sound_sigma:g})':<22} {len(on):>6} {m_on:>10.2f}")
    print(f"ratio on/off: {m_on / m_off:.2f}")


if __name__ == "__main__":
    main()
