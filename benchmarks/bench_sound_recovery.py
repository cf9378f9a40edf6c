"""The sound guard's recovery on pyramid34's S (issue 21): the ascent rung, and every cost's S.

Part 1, **the stall**: the guarded formation S is stepped (``min_sigma = TOL.sound_sigma``)
until the controller first takes the ascent rung (``sound_recovery``, level 3); from the
configuration before it, ``HOLD`` steps are taken on one rung each, the centre of mass held:

* the ascent rung (level 3 of the guarded ladder);
* the nominal shape (the paper's level 3, level 4 of the guarded ladder), what the
  ladder did before the ascent existed.

It prints sigma(R) and sigma(H) (its own numpy SVD of dense matrices) after 1, 5, 10 and 20 steps.

Part 2, **the S with each cost** under the guard (``larkit.locomote``, recovery on, as the
demo runs it): steps, rolls, recoveries, the steps by objective, the CoM path error, the
lowest sigma(R) over every frame and sigma(H) over the poses the robot stands in (own
SVD; frames followed by a roll frame are poses of a fall, docs/soundness.md), and whether
the peak actuator force (``larkit.soundness.run_soundness``; W the robot's weight) and
whether ``larkit check`` passed. ``--floor`` sets ``--min-sigma`` of these runs (default
``TOL.sound_sigma``). Runs go to ``OUT`` (default ``/tmp/bench_sound_recovery``).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_sound_recovery.py \\
        [--costs formation,min-rate,sparse] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from larkit.kinematics import centre_of_mass
from larkit.locomotion.contacts import contact_vertices
from larkit.locomotion.controller import Controller, LocomotionOptions, place_robot
from larkit.locomotion.paths import resolve_path
from larkit.locomotion.recovery import RecoveryState
from larkit.robots import get_robot
from larkit.tolerances import TOL

HOLD = 20


def dense_R(p: np.ndarray, edges: np.ndarray) -> np.ndarray:
    R = np.zeros((len(edges), p.size))
    for k, (i, j) in enumerate(edges):
        d = (p[i] - p[j]) / np.linalg.norm(p[i] - p[j])
        R[k, 3 * i : 3 * i + 3] = d
        R[k, 3 * j : 3 * j + 3] = -d
    return R


def own_sigmas(p: np.ndarray, edges: np.ndarray, contacts: np.ndarray) -> tuple[float, float]:
    R = dense_R(p, edges)
    C = np.zeros((3 * len(contacts), p.size))
    for r, v in enumerate(contacts):
        C[3 * r : 3 * r + 3, 3 * v : 3 * v + 3] = np.eye(3)
    sH = np.linalg.svd(np.vstack([R, C]), compute_uv=False)[p.size - 1]
    sR = np.linalg.svd(R, compute_uv=False)[p.size - 7]
    return float(sH), float(sR)


def stall() -> None:
    robot = get_robot("pyramid34")
    start = place_robot(robot, None)
    path = resolve_path("s-curve", centre_of_mass(start, robot.masses))
    ctl = Controller(robot, path, LocomotionOptions(cost="formation", min_sigma=TOL.sound_sigma), None)
    pos, t, wp, rs = start, 0.0, 0, RecoveryState()
    taken = 0
    while True:
        rec, rs2, stop = ctl.step(pos, t, wp, rs)
        assert rec is not None, stop
        if rec.level == 3:
            break
        pos, t, rs, taken = rec.positions, rec.time, rs2, taken + 1
        wp = ctl.next_waypoint(pos, wp)
        if taken >= 1000:
            raise SystemExit("the ascent rung was never taken in 1000 steps")
    sH0, sR0 = own_sigmas(pos, robot.edges, contact_vertices(pos, None))
    print(f"stall: the ascent rung first taken at step {taken + 1}; sigma(R) / sigma(H) there {sR0:.5f} / {sH0:.5f}")
    print()
    print(f"| rung (CoM held) | sigma(R) / sigma(H) after 1 | 5 | 10 | {HOLD} steps |")
    print("|---|---|---|---|---|")
    for name, level in (("raise sigma (guarded level 3)", 3), ("nominal shape (paper level 3)", 4)):
        p, tt, got = pos, t, {}
        for s in range(1, HOLD + 1):
            rec, _, stop = ctl.step(p, tt, wp, RecoveryState(level, 99, 0))
            if rec is None:
                got[s] = "stop: " + stop.reason
                break
            p, tt = rec.positions, rec.time
            if s in (1, 5, 10, HOLD):
                sH, sR = own_sigmas(p, robot.edges, np.flatnonzero(rec.contacts))
                got[s] = f"{sR:.5f} / {sH:.5f}"
        print(f"| {name} | " + " | ".join(got.get(s, "-") for s in (1, 5, 10, HOLD)) + " |")
    print()


def s_runs(costs: list[str], out: Path, floor: float) -> None:
    import larkit
    from larkit.soundness import run_soundness
    from larkit.trajectory import load_trajectory

    robot = get_robot("pyramid34")
    rows = []
    for cost in costs:
        d = out / cost
        s = larkit.locomote(
            "pyramid34", path="s-curve", cost=cost, min_sigma=floor, out=d, figures=False, progress=False
        ).summary
        traj = load_trajectory(d / "trajectory.npz")
        sound = run_soundness(d / "trajectory.npz")
        sH, sR, tipH = [], [], []
        for k in range(traj.n_frames):
            a, b = own_sigmas(traj.positions[k], robot.edges, np.flatnonzero(traj.contacts[k]))
            tipping = k + 1 < traj.n_frames and bool(traj.rolled[k + 1])
            (tipH if tipping else sH).append(a)
            sR.append(b)
        rows.append(
            (
                cost,
                "yes" if s["completed"] else f"no ({s['stop_reason']})",
                s["steps"],
                s["rolls"],
                s["recoveries"],
                json.dumps(s["steps_by_cost"]).replace('"', ""),
                f"{s['com_path_rms_error_m']:.3f}/{s['com_path_max_error_m']:.3f}",
                f"{min(sR):.6f}",
                f"{min(sH):.6f}",
                f"{min(tipH):.6f}" if tipH else "-",
                f"{sound['peak_force_N']:.0f} ({sound['peak_force_per_weight']:.2f} W)",
                s["check_ok"],
            )
        )
    print(f"pyramid34 S, --min-sigma {floor:g}, recovery on (runs in {out})")
    print()
    print(
        "| cost | completes | steps | rolls | recoveries | steps by objective | CoM RMS/max (m) "
        "| lowest sigma(R), all frames | lowest sigma(H), standing | lowest sigma(H), tipping "
        "| peak force (run_soundness) | check ok |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(str(c) for c in r) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--costs", default="formation,min-rate,sparse")
    ap.add_argument("--out", type=Path, default=Path("/tmp/bench_sound_recovery"))
    ap.add_argument("--skip-stall", action="store_true")
    ap.add_argument("--floor", type=float, default=TOL.sound_sigma, help="--min-sigma of the S runs")
    args = ap.parse_args()
    if not args.skip_stall:
        stall()
    if args.costs:
        s_runs([c for c in args.costs.split(",") if c], args.out, args.floor)


if __name__ == "__main__":
    main()
