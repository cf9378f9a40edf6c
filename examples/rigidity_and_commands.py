"""Analyse the paper's robot and turn a desired vertex motion into actuator commands.

Shows §III end to end: R(x), contact rows C, H = [R; C], the master/slave split of an
over-constrained network (eq. 8-10) and the forward kinematics x_dot = H^-1 [L_dot; F_dot].
"""

from __future__ import annotations

import numpy as np

from larkit.kinematics import H_matrix, contact_matrix, forward_kinematics, master_slave_split, rigidity_matrix
from larkit.rigidity import analyse
from larkit.robots import get_robot

robot = get_robot("pyramid34")
report = analyse(robot)
print(f"{robot.name}: rank {report.rank}, {report.n_self_stresses} redundant actuators")

R = rigidity_matrix(robot.positions, robot.edges)
on_ground = np.flatnonzero(robot.positions[:, 2] == 0)
C = contact_matrix(robot.n_vertices, on_ground, "xyz")  # feet held: no slip
H = H_matrix(R, C)

# Lift the apex layer by 5 cm/s: which actuator rates does that take?
x_dot = np.zeros((robot.n_vertices, 3))
x_dot[robot.positions[:, 2] == robot.positions[:, 2].max(), 2] = 0.05
L_dot = R @ x_dot.reshape(-1)
split = master_slave_split(H)
print(f"{len(split.master)} master rates, {len(split.slave)} slave rates")
assert split.is_realisable(np.concatenate([L_dot, np.zeros(C.shape[0])]))

# ...and back: the commanded rates reproduce the motion (eq. 7 in least squares).
sol = forward_kinematics(R, C, L_dot)
print(f"round trip error {np.abs(sol.x_dot - x_dot.reshape(-1)).max():.2e} m/s, realisable {sol.realisable}")
assert sol.realisable and np.allclose(sol.x_dot, x_dot.reshape(-1), atol=1e-9)
