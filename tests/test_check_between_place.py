"""The independent checker names WHERE a between-frames violation happens (issue 22, item 1).

The four cases of ``tests/test_between_steps.py`` (two actuators crossing, a joint dipping
below a step's edge, a length below its minimum mid-step, a joint angle closing and
reopening) as a four-frame trajectory whose only motion is between frames 1 and 2: the
frames themselves are feasible; the between-frames check must report the violation in
frame interval 1, on the right actuators, vertex or joint, at the parameter ``s`` of the
smallest value, which dense sampling of the straight line finds independently.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from larkit.check import check_trajectory, segment_pair_distance
from larkit.terrain import terrain_from_spec
from larkit.trajectory import Trajectory

S = np.linspace(0.0, 1.0, 100_001)  # dense samples of the straight line between frames 1 and 2
STEP = {"type": "step", "height": 0.1, "position": 0.0, "ramp": 0.01}


def four_frames(f0, f1, edges, **kw) -> Trajectory:
    """Frames ``f0, f0, f1, f1``: the robot moves only between frames 1 and 2."""
    P = np.asarray([f0, f0, f1, f1], dtype=float)
    terrain = kw.pop("terrain", None)
    return Trajectory(
        positions=P,
        edges=np.asarray(edges),
        time=0.1 * np.arange(4),
        min_length=kw.pop("min_length", 0.05),
        max_length=kw.pop("max_length", 10.0),
        diameter=kw.pop("diameter", 0.05),
        min_angle=kw.pop("min_angle", None),
        terrain=None if terrain is None else json.dumps(terrain),
    )


def line(f0, f1) -> np.ndarray:
    """Positions along the straight line, (len(S), n, 3)."""
    a, b = np.asarray(f0, float), np.asarray(f1, float)
    return a[None] + S[:, None, None] * (b - a)[None]


def crossing():
    A = [[0, 0, 1], [1, 0, 1]]
    f0, f1 = [*A, [0.5, -0.4, 0.8], [0.5, 0.6, 0.8]], [*A, [0.5, -0.4, 1.3], [0.5, 0.6, 1.3]]
    P = line(f0, f1)
    g = segment_pair_distance(P[:, 0], P[:, 1], P[:, 2], P[:, 3]) - 0.05
    return "clearance", four_frames(f0, f1, [[0, 1], [2, 3]]), (0, 1), g


def ground_dip():
    f0, f1 = [[-3, 0, 0.5], [-1, 0, 0.01]], [[-3, 0, 0.5], [1, 0, 0.12]]
    P = line(f0, f1)
    g = P[:, 1, 2] - terrain_from_spec(json.dumps(STEP)).height(P[:, 1, :2])
    return "ground", four_frames(f0, f1, [[0, 1]], terrain=STEP), (1,), g


def length_dip():
    f0, f1 = [[0, 0, 0.5], [1, 0.6, 0.5]], [[0, 0, 0.5], [-0.6, 0.6, 0.5]]
    P = line(f0, f1)
    g = np.linalg.norm(P[:, 1] - P[:, 0], axis=1) - 0.8
    return "min_length", four_frames(f0, f1, [[0, 1]], min_length=0.8), (0,), g


def angle_closing():
    base = [[0, 0, 0.3], [1, 0, 0.3]]
    f0, f1 = [*base, [2, 0.5, 0.3]], [*base, [2, -0.4, 0.3]]
    P = line(f0, f1)
    u, w = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    g = np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w)) - 0.15
    return "angle", four_frames(f0, f1, [[0, 1], [0, 2]], min_angle=0.15), (0, 0, 1), g


@pytest.mark.parametrize("case", [crossing, ground_dip, length_dip, angle_closing], ids=lambda c: c.__name__)
def test_checker_reports_the_violation_between_the_right_frames_at_the_right_place(case) -> None:
    name, tr, members, g = case()
    assert g[0] > 0 and g[-1] > 0 and g.min() < -0.02  # the premise: feasible ends, violated between
    rep = check_trajectory(tr)
    assert rep[name].ok  # every frame is feasible
    r = rep[f"{name}_between"]
    assert not r.ok and r.n_violations == 1
    assert r.frame == 1 and "between frames 1 and 2" in r.where
    assert r.members == members
    assert r.worst == pytest.approx(float(g.min()), abs=1e-5)
    m = re.search(r"s=([0-9.]+)", r.where)
    assert m is not None, r.where
    assert float(m.group(1)) == pytest.approx(float(S[np.argmin(g)]), abs=2e-3)
    assert not rep.ok
