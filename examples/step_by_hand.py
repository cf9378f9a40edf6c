"""One motion step by hand (Algorithm 1): contacts held, the centre of mass commanded, an objective.

The robot stands on the ground; its contact vertices are held still (eq. 6, ``C x_dot = 0``)
and the x, y rows of the centre-of-mass matrix (eq. 11) ask for 0.2 m/s along +x. The
step chooses the least actuator rates (eq. 14) that do that within every constraint.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

import larkit
from larkit.kinematics import centre_of_mass, com_matrix
from larkit.locomotion import contact_rows, contact_vertices
from larkit.locomotion.controller import place_robot

robot = larkit.get_robot("pyramid34")
x0 = place_robot(robot, None)  # put down on flat ground and settled
contacts = contact_vertices(x0)
v_cm = np.array([0.2, 0.0])  # m/s
A = sp.vstack([contact_rows(robot.n_vertices, contacts), com_matrix(robot.masses)[:2]], format="csr")
b = np.concatenate([np.zeros(3 * len(contacts)), v_cm])

dt = 0.1
step = larkit.next_config(robot, x0, larkit.objectives.MinRate(), dt, A_eq=A, b_eq=b)
assert step.ok, step.message
moved = centre_of_mass(step.positions, robot.masses) - centre_of_mass(x0, robot.masses)
held = float(np.abs(step.positions[contacts] - x0[contacts]).max())
print(f"{len(contacts)} contacts held to {held:.1e} m; CoM moved {moved[:2] / dt} m/s (asked {v_cm})")
rate = float(np.abs(step.L_dot).max())
print(f"largest actuator rate {rate:.4f} m/s (limit {robot.limits.rate_limit} m/s), {step.rounds} QP round(s)")
assert held < 1e-9 and np.allclose(moved[:2] / dt, v_cm, atol=1e-6)
