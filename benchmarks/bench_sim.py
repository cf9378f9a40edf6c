"""MuJoCo physics: steps per second, the S's wall time, the quasi-static limit and the statics agreement.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_sim.py [--quick] [--out DIR]``.
Prints tables (medians of repeats); writes DIR/speed.json and DIR/speed.png (default
``bench-sim/``). Plans come from ``larkit locomote ROBOT --path s-curve --cost formation``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np


def steps_per_second(robot, steps: int, repeats: int = 3) -> tuple[float, float]:
    """Median MuJoCo steps per second of a held robot: bare mj_step, and larkit's replay loop."""
    import mujoco

    from larkit.kinematics import lengths
    from larkit.sim.replay import build, replay

    bare = []
    for _ in range(repeats):
        sm = build(robot.positions, robot.edges, robot.limits, robot.masses)
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(sm.model, sm.data)
        bare.append(steps / (time.perf_counter() - t0))
    loop = []
    L = lengths(robot.positions, robot.edges)
    dt_plan = steps * 5e-4 / 10
    for _ in range(repeats):
        sm = build(robot.positions, robot.edges, robot.limits, robot.masses)
        t0 = time.perf_counter()
        for _ in replay(sm, dt_plan * np.arange(11), np.tile(L, (11, 1)), settle_s=0.0):
            pass
        loop.append(steps / (time.perf_counter() - t0))
    return statistics.median(bare), statistics.median(loop)


def plan(robot: str, out: Path) -> Path:
    from larkit.cli import main

    run = out / f"plan-{robot}"
    if not (run / "trajectory.npz").exists():
        main(["locomote", robot, "--path", "s-curve", "--cost", "formation", "--out", str(run), "--quiet"])
    return run / "trajectory.npz"


def statics_agreement() -> list[tuple[str, float, float]]:
    from larkit.robots import get_robot
    from larkit.sim.mjcf import joint_masses
    from larkit.sim.statics_check import elastic_forces, held_forces, mujoco_contact_stiffness

    rows = []
    for name in ("pyramid34", "braced-cube", "octahedron"):
        r = get_robot(name)
        for seed in range(3):
            rng = np.random.default_rng(seed)
            P = r.positions.copy()
            g = P[:, 2] < 1e-9
            P[~g] += rng.uniform(-0.1, 0.1, size=(int((~g).sum()), 3))
            P[g, :2] += rng.uniform(-0.1, 0.1, size=(int(g.sum()), 2))
            m = rng.uniform(0.5, 2.0, len(P))
            h = held_forces(P, r.edges, r.limits, m, settle_s=1.0)
            ct = np.flatnonzero(g)
            e = elastic_forces(
                P,
                r.edges,
                r.limits,
                m,
                ct,
                contact_stiffness=mujoco_contact_stiffness(joint_masses(m, r.edges, r.limits)[ct]),
            )
            rigid = elastic_forces(P, r.edges, r.limits, m, ct)
            rel = np.abs(h.axial_force - e.axial_force).max() / np.abs(e.axial_force).max()
            rel_rigid = np.abs(h.axial_force - rigid.axial_force).max() / np.abs(rigid.axial_force).max()
            rows.append((f"{name} seed {seed}", float(rel), float(rel_rigid)))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer steps and factors")
    ap.add_argument("--out", default="bench-sim")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from larkit.robots import get_robot
    from larkit.sim.speed import DEFAULT_FACTORS, TABLE_HEADER, following_limit, plot_speed, speed_sweep, table_rows
    from larkit.trajectory import load_trajectory

    steps = 2000 if args.quick else 10000
    print("## MuJoCo steps per second (0.5 ms steps; median of 3)")
    print("| robot | joints | actuators | bare mj_step (steps/s) | replay loop (steps/s) | real-time factor |")
    print("|---|---|---|---|---|---|")
    for name in ("pyramid34", "octet-4x3x3"):
        robot = get_robot(name)
        bare, loop = steps_per_second(robot, steps if name == "pyramid34" else steps // 5)
        print(f"| {name} | {robot.n_vertices} | {robot.n_edges} | {bare:,.0f} | {loop:,.0f} | {loop * 5e-4:.2f} |")
    print()
    print("## Held forces: MuJoCo against the elastic solve (max |diff| / max |force|, axial)")
    print("| robot | elastic, MuJoCo's contact spring | elastic, rigid supports |")
    print("|---|---|---|")
    for label, rel, rel_rigid in statics_agreement():
        print(f"| {label} | {rel:.1e} | {rel_rigid:.3f} |")
    print()
    factors = (1.0, 8.0) if args.quick else DEFAULT_FACTORS
    rows = []
    for robot in ("pyramid34", "octahedron"):
        traj = load_trajectory(plan(robot, out))
        rows += speed_sweep(traj, factors, out / f"speed-{robot}", label=robot)
    print("## How fast can the S be run? (formation cost, mu 0.5)")
    print("| " + " | ".join(TABLE_HEADER) + " |")
    print("|" + "---|" * len(TABLE_HEADER))
    for row in table_rows(rows):
        print("| " + " | ".join(row) + " |")
    for robot in ("pyramid34", "octahedron"):
        print(f"{robot}: {following_limit([r for r in rows if r['robot'] == robot])}")
    import json

    (out / "speed.json").write_text(json.dumps(rows, indent=1))
    plot_speed(rows, out / "speed.png")
    print(f"wrote {out / 'speed.json'} and {out / 'speed.png'}")


if __name__ == "__main__":
    main()
