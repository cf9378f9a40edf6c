"""MuJoCo's held forces against the statics model, larkit.statics (rigid, no-slip supports).

The statics model is built on another branch: this module runs once both are merged
(before that, ``larkit.statics`` does not exist and the module is skipped as a whole).
With contacts 16 times stiffer than the default (solref 1 ms, 0.25 ms steps) the two
agree within 0.7 % of the largest force on pyramid34 and the braced cube, seeded
perturbations (``benchmarks/bench_sim_statics.py``); the test asks for 2 %. At the
default contacts (about 6 times as stiff as the members) the indeterminate reactions of
more than three supports differ by up to 9 %, which ``docs/dynamics.md`` states.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")
statics = pytest.importorskip("larkit.statics")

from larkit.model import Robot  # noqa: E402
from larkit.robots import get_robot  # noqa: E402
from larkit.sim.mjcf import SimParams  # noqa: E402
from larkit.sim.statics_check import held_forces  # noqa: E402

STIFF_CONTACTS = SimParams(contact_timeconst=1e-3, timestep=2.5e-4)


@pytest.mark.parametrize("name,seed", [("pyramid34", None), ("pyramid34", 0), ("braced-cube", 1), ("octahedron", 2)])
def test_held_forces_agree_with_larkit_statics(name, seed):
    r = get_robot(name)
    P = r.positions.copy()
    g = P[:, 2] < 1e-9
    m = np.asarray(r.masses, dtype=float)
    if seed is not None:
        rng = np.random.default_rng(seed)
        P[~g] += rng.uniform(-0.1, 0.1, size=(int((~g).sum()), 3))
        P[g, :2] += rng.uniform(-0.1, 0.1, size=(int(g.sum()), 2))
        m = rng.uniform(0.5, 2.0, len(P))
    st = statics.solve_statics(Robot(r.name, P, r.edges, r.limits, m), P, np.flatnonzero(g))
    held = held_forces(P, r.edges, r.limits, m, settle_s=1.0, params=STIFF_CONTACTS)
    assert np.abs(held.axial_force - st.axial_force).max() < 0.02 * np.abs(st.axial_force).max()
    assert np.abs(held.contact_force - st.contact_force).max() < 0.02 * np.abs(st.contact_force).max()
