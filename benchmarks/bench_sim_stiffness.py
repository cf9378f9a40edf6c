"""How stiff must the simulated actuators be? The choice of SimParams' stiffness, damping and time step.

Replays the first 66 frames of the paper's S (pyramid34, formation; up to just before its
first roll, where sigma_min(R) falls from 0.35 to 0.09) and prints, per setting, the
largest shape error (the simulated joints against the planned ones after the best rigid
alignment, Kabsch), the largest axial force, and the wall time.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_sim_stiffness.py PLAN.npz``
(PLAN from ``larkit locomote pyramid34 --path s-curve --cost formation``).
"""

from __future__ import annotations

import sys
import time

import numpy as np


def shape_error(P: np.ndarray, Q: np.ndarray) -> float:
    """Largest joint distance (m) after the best rigid alignment of P onto Q."""
    Pc, Qc = P - P.mean(0), Q - Q.mean(0)
    U, _, Vt = np.linalg.svd(Pc.T @ Qc)
    D = np.eye(3)
    D[2, 2] = np.sign(np.linalg.det(U @ Vt))
    return float(np.linalg.norm(Pc @ (U @ D @ Vt) - Qc, axis=1).max())


def main() -> None:
    from larkit.sim.mjcf import SimParams
    from larkit.sim.replay import SimulationUnstableError, build, replay
    from larkit.trajectory import load_trajectory

    tr = load_trajectory(sys.argv[1])
    K = 66
    print("| stiffness (N/m) | damping ratio | time step (s) | max shape error (mm) | max axial force (N) | wall (s) |")
    print("|---|---|---|---|---|---|")
    for k, zeta, dt in (
        (1e5, 0.5, 5e-4),
        (3e5, 0.5, 5e-4),
        (1e6, 0.5, 5e-4),
        (1e6, 0.1, 5e-4),
        (1e6, 1.0, 5e-4),
        (1e7, 0.5, 5e-4),
        (1e7, 0.5, 1e-4),
    ):
        params = SimParams(stiffness=k, damping_ratio=zeta, timestep=dt)
        sm = build(tr.positions[0], tr.edges, tr.limits(), tr.masses, params=params)
        t0 = time.perf_counter()
        err, force = 0.0, 0.0
        try:
            for f in replay(sm, tr.time[: K + 1], tr.lengths[: K + 1], settle_s=0.0):
                err = max(err, shape_error(f.positions, tr.positions[f.plan_frame]))
                force = max(force, float(np.abs(f.tension).max()))
            row = f"{1e3 * err:.2f} | {force:.0f}"
        except SimulationUnstableError:
            row = "unstable | –"
        print(f"| {k:.0e} | {zeta:g} | {dt:g} | {row} | {time.perf_counter() - t0:.1f} |")


if __name__ == "__main__":
    main()
