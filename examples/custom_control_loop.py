"""A custom control loop from ``next_config`` and the rolling functions.

Each step holds the contacts, drives the centre of mass toward a goal and lets the robot
roll when its centre of mass leaves the support polygon (section IV-D): the loop of
``larkit.locomote`` reduced to its bones, without recovery, faults or records.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

import larkit
from larkit.kinematics import centre_of_mass, com_matrix
from larkit.locomotion import contact_rows, contact_vertices, roll_until_supported, settle

robot = larkit.get_robot("octet-1x1x1")
x = settle(robot.positions, robot.masses).positions
goal = centre_of_mass(x, robot.masses)[:2] + np.array([0.8, 0.0])
M_xy = com_matrix(robot.masses)[:2]
objective = larkit.objectives.MinRate()
dt, speed, rolls = 0.1, 0.1, 0

for k in range(200):
    com = centre_of_mass(x, robot.masses)[:2]
    to_go = goal - com
    if np.hypot(*to_go) < 0.02:
        break
    v = to_go / np.hypot(*to_go) * min(speed, np.hypot(*to_go) / dt)
    contacts = contact_vertices(x)
    A = sp.vstack([contact_rows(robot.n_vertices, contacts), M_xy], format="csr")
    b = np.concatenate([np.zeros(3 * len(contacts)), v])
    step = larkit.next_config(robot, x, objective, dt, A_eq=A, b_eq=b)
    if not step.ok:
        raise SystemExit(f"no feasible step at {k}: {step.message}")
    new = step.positions.copy()
    new[contacts] = x[contacts]  # held exactly: drop the QP's round-off on held coordinates
    rolled = roll_until_supported(new, robot.masses)
    x, rolls = rolled.positions, rolls + rolled.n_rolls
    x[:, 2] -= min(0.0, float(x[:, 2].min()))  # round-off of a roll may put a vertex a hair below 0

print(f"reached the goal within {np.hypot(*(goal - centre_of_mass(x, robot.masses)[:2])):.3f} m "
      f"after {k} steps and {rolls} roll(s)")  # fmt: skip
assert np.hypot(*(goal - centre_of_mass(x, robot.masses)[:2])) < 0.02
