"""Cross-validation: forces of a configuration held still in MuJoCo against an independent elastic solve.

The independent method (``larkit.sim.statics_check.elastic_forces``) is a dense linear
solve of the truss stiffness ``R^T diag(k) R`` with supports that do not slide and sink
on MuJoCo's documented soft-contact spring; it shares nothing with MuJoCo but the model's
parameters. Agreement measured: <= 1e-4 of the largest force on pyramid34 and on seeded
random robots (``benchmarks/bench_sim.py`` prints it); the tests ask for 1e-3.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from larkit.kinematics import rigidity_matrix
from larkit.model import ActuatorLimits
from larkit.robots import get_robot
from larkit.sim.mjcf import joint_masses
from larkit.sim.statics_check import elastic_forces, held_forces, mujoco_contact_stiffness

#: MuJoCo against the elastic solve, relative to the largest force: measured <= 1e-4.
AGREEMENT = 1e-3


def random_grounded_robot(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A seeded random infinitesimally rigid robot: 4 joints on the ground, 4 above, random masses and edges."""
    rng = np.random.default_rng(seed)
    while True:
        ground = np.column_stack([rng.uniform(0, 1.5, (4, 2)), np.zeros(4)])
        top = np.column_stack([rng.uniform(0, 1.5, (4, 2)), rng.uniform(0.4, 1.2, 4)])
        P = np.vstack([ground, top])
        edges = np.array([(i, j) for i in range(8) for j in range(i + 1, 8) if rng.random() < 0.7])
        L = np.linalg.norm(P[edges[:, 0]] - P[edges[:, 1]], axis=1)
        if len(edges) >= 18 and L.min() > 0.2 and np.linalg.matrix_rank(rigidity_matrix(P, edges, dense=True)) == 18:
            return P, edges, rng.uniform(0.5, 2.0, 8)


def compare(P: np.ndarray, edges: np.ndarray, masses: np.ndarray, limits: ActuatorLimits) -> tuple[float, float]:
    held = held_forces(P, edges, limits, masses, mu=0.8, settle_s=1.0)
    contacts = np.flatnonzero(P[:, 2] <= 1e-9)
    assert held.contacts.tolist() == contacts.tolist()
    assert held.kinetic_energy < 1e-12  # at rest
    kc = mujoco_contact_stiffness(joint_masses(masses, edges, limits)[contacts])
    ref = elastic_forces(P, edges, limits, masses, contacts, contact_stiffness=kc)
    axial = np.abs(held.axial_force - ref.axial_force).max() / np.abs(ref.axial_force).max()
    contact = np.abs(held.contact_force - ref.contact_force).max() / np.abs(ref.contact_force).max()
    # the weight is carried by the ground in both
    total = masses.sum() * 9.81
    assert abs(held.contact_force[:, 2].sum() - total) < 1e-6 * total
    assert abs(ref.contact_force[:, 2].sum() - total) < 1e-9 * total
    return float(axial), float(contact)


def test_pyramid34_held_forces_agree_with_the_elastic_solve():
    robot = get_robot("pyramid34")
    axial, contact = compare(robot.positions, robot.edges, np.asarray(robot.masses), robot.limits)
    assert axial < AGREEMENT and contact < AGREEMENT


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_robots_held_forces_agree_with_the_elastic_solve(seed):
    P, edges, masses = random_grounded_robot(seed)
    limits = ActuatorLimits(min_length=0.1, max_length=3.0, diameter=0.05)
    axial, contact = compare(P, edges, masses, limits)
    assert axial < AGREEMENT and contact < AGREEMENT


def test_rigid_supports_are_not_what_mujoco_does():
    """The check has teeth: with rigid supports instead of MuJoCo's contact spring, pyramid34 differs by > 1 %."""
    robot = get_robot("pyramid34")
    held = held_forces(robot.positions, robot.edges, robot.limits, robot.masses, settle_s=1.0)
    rigid = elastic_forces(robot.positions, robot.edges, robot.limits, robot.masses, held.contacts)
    assert np.abs(held.axial_force - rigid.axial_force).max() > 0.01 * np.abs(rigid.axial_force).max()
