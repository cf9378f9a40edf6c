"""Small hand-made trajectories in the trajectory format, for tests and examples of the outputs.

They are kinematic pictures (an octahedron that travels or morphs), not results of the
motion step: the outputs only need the recorded arrays.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["OCTAHEDRON_EDGES", "synthetic_trajectory"]

#: Octahedron on vertices 0..5 = +x, -x, +y, -y, +z, -z: every pair except the 3 opposite ones.
OCTAHEDRON_EDGES = np.array(
    [[0, 2], [0, 3], [0, 4], [0, 5], [1, 2], [1, 3], [1, 4], [1, 5], [2, 4], [2, 5], [3, 4], [3, 5]], dtype=np.int64
)
_FACES = np.array(
    [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]], dtype=np.int64
)


def _nominal(size: float) -> np.ndarray:
    p = size * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64)
    p[:, 2] += size  # bottom vertex on the ground
    return p


def synthetic_trajectory(
    task: str = "locomotion", n_frames: int = 40, *, duration: float = 3.9, seed: int = 0
) -> dict[str, Any]:
    """A trajectory dict of an octahedron (6 vertices, 12 actuators) of ~1 m.

    ``task="locomotion"``: the robot breathes while its centre of mass follows four
    waypoints over ``duration`` seconds. ``task="morph"``: it deforms toward a flattened target with
    ``target_points`` and ``faces``. The dict holds every key of the format including
    ``lengths``, ``length_rates`` (forward differences, last row zero) and ``com``.
    """
    rng = np.random.default_rng(seed)
    T = int(n_frames)
    time = np.linspace(0.0, duration, T)  # the same motion whatever the frame count
    dt = time[1] - time[0] if T > 1 else 1.0
    base = _nominal(0.5)
    phase = rng.uniform(0, 2 * np.pi, size=(6, 1))
    s = np.linspace(0.0, 1.0, T)
    out: dict[str, Any] = {}
    if task == "locomotion":
        waypoints = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0]])
        seg = np.minimum((s * 3).astype(int), 2)
        frac = s * 3 - seg
        path = waypoints[seg] + frac[:, None] * (waypoints[seg + 1] - waypoints[seg])
        wobble = 1.0 + 0.08 * np.sin(2 * np.pi * s[:, None, None] * 2 + phase[None])
        positions = (base - [0, 0, 0.5])[None] * wobble + [0, 0, 0.5]
        positions[:, :, :2] += path[:, None, :]
        positions[:, :, 2] -= positions[:, :, 2].min(axis=1, keepdims=True)  # keep a vertex on the ground
        out["waypoints"] = waypoints
        out["contacts"] = positions[:, :, 2] < 1e-9
    elif task == "morph":
        target_vertices = base * [1.4, 1.4, 0.6]
        positions = base[None] + s[:, None, None] ** 0.7 * (target_vertices - base)[None]
        u = rng.uniform(-1, 1, size=(200, 3))
        u /= np.abs(u).max(axis=1, keepdims=True)  # points on the cube surface
        out["target_points"] = 0.5 * u * [0.7, 0.7, 0.3] + [0, 0, 0.35]
        out["faces"] = _FACES
    else:
        raise ValueError(f"task must be 'locomotion' or 'morph', got {task!r}")
    edges = OCTAHEDRON_EDGES
    lengths = np.linalg.norm(positions[:, edges[:, 0]] - positions[:, edges[:, 1]], axis=2)
    rates = np.zeros_like(lengths)
    rates[:-1] = np.diff(lengths, axis=0) / dt
    out.update(
        positions=positions,
        edges=edges,
        time=time,
        min_length=0.4,
        max_length=1.2,
        diameter=0.02,
        rate_limit=0.5,
        lengths=lengths,
        length_rates=rates,
        com=positions.mean(axis=1),
        masses=np.ones(6),
        task=task,
        robot_name="octahedron",
    )
    return out
