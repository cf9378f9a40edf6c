"""A morph to your own point cloud: points on a squashed sphere, given as an array."""

from __future__ import annotations

import numpy as np

import larkit

rng = np.random.default_rng(0)
d = rng.normal(size=(400, 3))
cloud = d / np.linalg.norm(d, axis=1, keepdims=True) * np.array([1.0, 1.0, 0.6])  # m, placed by the morph

run = larkit.morph("pyramid34", target=cloud, iterations=40, descent="scaled")
s = run.summary
print(f"{s['stop_reason']} after {s['iterations']} iterations:")
print(f"  Chamfer {s['chamfer_initial']:.4f} -> {s['chamfer_distance']:.4f} m")
print(f"  Hausdorff {s['hausdorff_initial']:.4f} -> {s['hausdorff_distance']:.4f} m")
print(f"largest constraint violation {s['max_constraint_violation']:.2g}, check ok: {s['check_ok']}")
assert s["chamfer_distance"] < s["chamfer_initial"] and s["check_ok"]
