"""The paper's locomotion experiment (section IV-D, Fig. 4): pyramid34 along the S.

Every cost with and without recovery, then terrain and fault variants with the formation
cost; prints one table row per run. Usage::

    .venv/bin/python benchmarks/bench_locomotion.py [--out DIR] [--only paper|variants] [--repeats N]

Wall time is the run loop and the final check (figures are not drawn); with ``--repeats``
the median over repeats is shown (the trajectory is identical each time).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from larkit.cli.cmd_locomote import parse_terrain
from larkit.locomotion.controller import COSTS, LocomotionOptions
from larkit.locomotion.paths import resolve_path
from larkit.locomotion.rundir import run_locomotion
from larkit.robots import get_robot

ROBOT = "pyramid34"
SPEED, DT = 0.2, 0.1


def runs(only: str) -> list[tuple[str, dict, str]]:
    out = []
    if only in ("all", "paper"):
        for cost in COSTS:
            for recovery in (False, True):
                out.append(
                    (f"{cost} {'recovery' if recovery else 'paper'}", {"cost": cost, "recovery": recovery}, "flat")
                )
    if only in ("all", "variants"):
        out += [
            ("formation slope 5 deg", {"cost": "formation"}, "slope:5"),
            ("formation step 0.2 m", {"cost": "formation"}, "step:0.2"),
            (
                "formation actuator 40 locked @10 s",
                {"cost": "formation", "fail_actuator": 40, "fail_time": 10.0},
                "flat",
            ),
        ]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--only", choices=("all", "paper", "variants"), default="all")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    base = args.out or Path(tempfile.mkdtemp(prefix="bench-locomotion-"))
    robot = get_robot(ROBOT)
    head = (
        f"{'run':<36} {'done':>5} {'wp':>4} {'steps':>5} {'rolls':>5} {'recov':>5} {'rms m':>6} {'max m':>6} "
        f"{'viol':>8} {'step ms':>7} {'wall s':>6}  stop"
    )
    print(f"{ROBOT} along the S ({DT} s steps, {SPEED} m/s); run directories under {base}")
    print(head)
    print("-" * len(head))
    for label, opts, terrain_spec in runs(args.only):
        walls = []
        for r in range(args.repeats):
            terrain = parse_terrain(terrain_spec, robot.positions)
            options = LocomotionOptions(speed=SPEED, dt=DT, **opts)
            out = base / label.replace(" ", "_").replace("@", "at") / str(r)
            s = run_locomotion(
                robot, lambda com: resolve_path("s-curve", com), options, out, terrain=terrain, figures=False
            )
            walls.append(s["wall_time_s"])
        print(
            f"{label:<36} {'yes' if s['completed'] else 'no':>5} {s['waypoints_reached']:>2}/{s['waypoints_total']} "
            f"{s['steps']:>5} {s['rolls']:>5} {s['recoveries']:>5} {s['com_path_rms_error_m']:>6.3f} "
            f"{s['com_path_max_error_m']:>6.3f} {s['max_constraint_violation']:>8.1e} "
            f"{s['step_time_median_ms'] or float('nan'):>7.1f} {statistics.median(walls):>6.1f}  "
            f"{s['stop_reason']}" + (f" at t={s['stop']['time']:.1f} s" if s["stop_reason"] == "infeasible" else ""),
            flush=True,
        )


if __name__ == "__main__":
    main()
