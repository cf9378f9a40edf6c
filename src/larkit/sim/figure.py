"""The figure of a replay: planned against simulated CoM path, slip and forces over time."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .metrics import slip_per_frame

__all__ = ["plot_physics"]


def plot_physics(traj: Any, rows: dict[str, list[Any]], masses: np.ndarray, out: str | Path) -> Path:
    """Write a three-panel PNG: CoM paths (top view), slip (m) and the largest |axial force| (N) over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..locomotion.contacts import height_above_ground

    P = np.stack(rows["positions"])
    t = np.asarray(rows["time"])
    w = masses / masses.sum()
    c_sim = np.einsum("tnk,n->tk", P, w)
    c_plan = np.einsum("tnk,n->tk", traj.positions, w)
    terrain = traj.terrain_model()
    contact = np.stack([height_above_ground(p, terrain) for p in P]) <= 2e-3
    slip = slip_per_frame(P, contact).max(axis=1)
    force = np.abs(np.stack(rows["tension"])).max(axis=1)
    fig, ax = plt.subplots(1, 3, figsize=(14, 4.2))
    ax[0].plot(c_plan[:, 0], c_plan[:, 1], "-", color="tab:blue", label="planned")
    ax[0].plot(c_sim[:, 0], c_sim[:, 1], "--", color="tab:red", label="simulated (MuJoCo)")
    ax[0].set_xlabel("x (m)")
    ax[0].set_ylabel("y (m)")
    ax[0].set_aspect("equal", adjustable="datalim")
    ax[0].set_title("centre of mass, top view")
    ax[0].legend(fontsize=8)
    ax[1].plot(t, 1e3 * slip, color="tab:orange")
    ax[1].set_xlabel("simulated time (s)")
    ax[1].set_ylabel("largest slip of a contact (mm)")
    ax[1].set_title("slip")
    ax[2].plot(t, force, color="tab:green")
    ax[2].set_xlabel("simulated time (s)")
    ax[2].set_ylabel("largest |axial force| (N)")
    ax[2].set_title("actuator forces")
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
