"""Locomotion along your own waypoints through the API, plotting the centre-of-mass path.

``larkit.locomote`` runs in memory (nothing is written); the figure is this script's own.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import larkit

waypoints = np.array([[0.25, 0.0], [0.25, 0.2]])  # x, y (m), absolute
run = larkit.locomote("octet-1x1x1", path=waypoints, speed=0.1, max_steps=200)
s = run.summary
print(f"{s['stop_reason']}: {s['waypoints_reached']}/{s['waypoints_total']} waypoints in {s['steps']} steps,")
print(f"  {s['rolls']} rolls, CoM within {s['com_path_max_error_m']:.3f} m of the path, check ok: {s['check_ok']}")

com = run.trajectory.com
fig, ax = plt.subplots(figsize=(4, 4))
ax.plot(com[:, 0], com[:, 1], label="centre of mass")
ax.plot(*np.vstack([com[:1, :2], waypoints]).T, "o--", label="waypoints")
ax.set_xlabel("x (m)")
ax.set_ylabel("y (m)")
ax.set_aspect("equal")
ax.legend()
fig.savefig("com_path.png", dpi=80)
print("wrote com_path.png")
assert s["completed"] and s["check_ok"]
