"""A custom objective: your own class used in a locomotion run.

An objective needs a ``name`` and ``qp_data(robot, positions, R)`` returning the QP's
``P`` and ``q`` over ``x_dot`` (:class:`larkit.objectives.ObjectiveData`). This one is
eq. 14's least actuator rates plus a weight on vertical vertex speed, so the robot keeps
its joints from bobbing up and down while it walks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

import larkit
from larkit.objectives import ObjectiveData


@dataclass(frozen=True)
class CalmRates:
    """``||R x_dot||^2 + w ||x_dot_z||^2 + eps ||x_dot||^2`` (halved, as every larkit cost)."""

    vertical_weight: float = 1.0
    eps: float = 1e-6
    name: str = "calm-rates"

    def qp_data(self, robot: larkit.Robot, positions: np.ndarray, R: sp.csr_matrix) -> ObjectiveData:
        n3 = R.shape[1]
        z = np.zeros(n3)
        z[2::3] = self.vertical_weight  # vertex-major ordering: x = positions.reshape(-1)
        P = (R.T @ R + sp.diags(z + self.eps)).tocsr()
        return ObjectiveData(P, np.zeros(n3))


path = np.array([[0.2, 0.0]])
plain = larkit.locomote("octet-1x1x1", path=path, cost="min-rate", speed=0.1, max_steps=100)
calm = larkit.locomote("octet-1x1x1", path=path, cost=CalmRates(), speed=0.1, max_steps=100)
for run in (plain, calm):
    z_speed = np.abs(np.diff(run.trajectory.positions[:, :, 2], axis=0)).sum() / run.trajectory.time[-1]
    print(f"{run.summary['cost']:>10}: {run.summary['stop_reason']}, {run.summary['steps']} steps, "
          f"summed vertical joint speed {z_speed:.4f} m/s, check ok: {run.summary['check_ok']}")  # fmt: skip
assert calm.summary["cost"] == "calm-rates" and calm.summary["check_ok"]
