"""The statics parameters of the model (issue 15, item 1): robot file, defaults, trajectory keys."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from larkit.errors import InputError
from larkit.model import DEFAULT_STIFFNESS, ActuatorLimits
from larkit.robot_io import load_robot, save_robot
from larkit.robots import get_robot
from larkit.trajectory import TrajectoryWriter, load_trajectory

FORCES = {"mass": 0.4, "stiffness": 2.5e5, "max_compression": 300.0, "max_tension": 450.0}


def _forceful(name: str = "tetrahedron"):
    robot = get_robot(name)
    return robot.with_limits(**FORCES)


def test_defaults_mean_no_force_parameters() -> None:
    lim = ActuatorLimits(0.5, 2.0, 0.05)
    assert lim.mass == 0.0 and lim.stiffness is None and lim.max_compression is None and lim.max_tension is None
    assert lim.axial_stiffness == DEFAULT_STIFFNESS
    assert not lim.has_force_parameters
    assert ActuatorLimits(0.5, 2.0, 0.05, max_tension=10.0).has_force_parameters


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("mass", float("nan"), "actuator.mass"),
        ("stiffness", -1.0, "actuator.stiffness"),
        ("max_compression", float("inf"), "actuator.max_compression"),
        ("max_tension", True, "actuator.max_tension"),
    ],
)
def test_bad_values_are_refused(field: str, value: float, message: str) -> None:
    with pytest.raises(InputError, match=message):
        ActuatorLimits(0.5, 2.0, 0.05, **{field: value})


def test_robot_file_round_trip(tmp_path: Path) -> None:
    robot = _forceful()
    path = save_robot(robot, tmp_path / "r.json")
    assert json.loads(path.read_text())["actuator"]["max_tension"] == 450.0
    back = load_robot(path)
    assert back.limits == robot.limits
    assert back.limits.axial_stiffness == 2.5e5


def test_trajectory_records_the_parameters(tmp_path: Path) -> None:
    robot = _forceful()
    with TrajectoryWriter(tmp_path / "t.npz", robot, task="locomotion", static={"mu": 0.6}) as w:
        w.append(0.0, robot.positions)
        w.append(0.1, robot.positions + 0.01)
    traj = load_trajectory(tmp_path / "t.npz")
    assert traj.actuator_mass == 0.4 and traj.stiffness == 2.5e5 and traj.mu == 0.6
    assert traj.max_compression == 300.0 and traj.max_tension == 450.0
    assert traj.limits() == robot.limits
    with np.load(tmp_path / "t.npz") as npz:
        assert {"actuator_mass", "stiffness", "max_compression", "max_tension", "mu"} <= set(npz.files)


def test_trajectory_without_parameters_has_no_keys(tmp_path: Path) -> None:
    robot = get_robot("tetrahedron")
    with TrajectoryWriter(tmp_path / "t.npz", robot, task="locomotion") as w:
        w.append(0.0, robot.positions)
    with np.load(tmp_path / "t.npz") as npz:
        assert not {"actuator_mass", "stiffness", "max_compression", "max_tension", "mu"} & set(npz.files)
    assert load_trajectory(tmp_path / "t.npz").limits() == robot.limits


def test_trajectory_refuses_a_negative_limit(tmp_path: Path) -> None:
    robot = _forceful()
    with TrajectoryWriter(tmp_path / "t.npz", robot, task="locomotion") as w:
        w.append(0.0, robot.positions)
    with np.load(tmp_path / "t.npz") as npz:
        data = dict(npz)
    data["max_tension"] = np.array(-3.0)
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(InputError, match="key 'max_tension': must be positive"):
        load_trajectory(tmp_path / "bad.npz")
