"""MuJoCo's held forces against larkit.statics.solve_statics (the statics model: rigid, no-slip supports).

Needs the statics model (branch ``statics``; run on a tree that has it). Prints, per robot
(nominal and seeded perturbations: joints moved by up to 0.1 m, masses 0.5-2 kg), the
largest difference of the axial forces and of the contact forces relative to the largest
force, at the default MuJoCo parameters (contact spring ~6x the member stiffness) and
with contacts 16x stiffer (solref 1 ms, 0.25 ms steps).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_sim_statics.py``.
"""

from __future__ import annotations

import numpy as np


def main() -> None:
    try:
        from larkit.statics import solve_statics
    except ImportError:
        print("larkit.statics is not in this tree: nothing to compare (see benchmarks/bench_sim.py)")
        return
    from larkit.model import Robot
    from larkit.robots import get_robot
    from larkit.sim.mjcf import SimParams
    from larkit.sim.statics_check import held_forces

    settings = {
        "default (solref 4 ms)": SimParams(),
        "stiff contacts (solref 1 ms)": SimParams(contact_timeconst=1e-3, timestep=2.5e-4),
    }
    print("| robot | seed | " + " | ".join(f"{k}: axial / contact" for k in settings) + " |")
    print("|---|---|" + "---|" * len(settings))
    for name in ("pyramid34", "braced-cube", "octahedron"):
        for seed in (None, 0, 1, 2):
            r = get_robot(name)
            P = r.positions.copy()
            g = P[:, 2] < 1e-9
            m = np.asarray(r.masses, dtype=float)
            if seed is not None:
                rng = np.random.default_rng(seed)
                P[~g] += rng.uniform(-0.1, 0.1, size=(int((~g).sum()), 3))
                P[g, :2] += rng.uniform(-0.1, 0.1, size=(int(g.sum()), 2))
                m = rng.uniform(0.5, 2.0, len(P))
            st = solve_statics(Robot(r.name, P, r.edges, r.limits, m), P, np.flatnonzero(g))
            cells = []
            for params in settings.values():
                h = held_forces(P, r.edges, r.limits, m, settle_s=1.0, params=params)
                a = np.abs(h.axial_force - st.axial_force).max() / np.abs(st.axial_force).max()
                c = np.abs(h.contact_force - st.contact_force).max() / np.abs(st.contact_force).max()
                cells.append(f"{a:.4f} / {c:.4f}")
            print(f"| {name} | {'nominal' if seed is None else seed} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
