"""Robot files: the documented format, round trips, and one clear error per bad file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from larkit.errors import InfeasibleStartError, RobotFileError
from larkit.robot_io import check_length_limits, load_robot, resolve_robot, save_robot
from larkit.robots import get_robot, list_robots

ISSUE_EXAMPLE = {
    "name": "tetrahedron",
    "vertices": [[0, 0, 0], [1, 0, 0], [0.5, 0.866, 0], [0.5, 0.289, 0.816]],
    "edges": [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]],
    "actuator": {"min_length": 0.5, "max_length": 2.0, "diameter": 0.05},
}


def _write(tmp_path: Path, data: object, name: str = "robot.json") -> Path:
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else json.dumps(data))
    return p


def test_reads_the_documented_example(tmp_path: Path) -> None:
    robot = load_robot(_write(tmp_path, ISSUE_EXAMPLE))
    assert robot.name == "tetrahedron" and robot.n_vertices == 4 and robot.n_edges == 6
    assert robot.limits.diameter == 0.05 and robot.limits.rate_limit is None
    np.testing.assert_array_equal(robot.masses, np.ones(4))


@pytest.mark.parametrize("name", [n for n, _ in list_robots()[:-1]] + ["octet-2x2x1"])
def test_round_trip_is_exact(tmp_path: Path, name: str) -> None:
    robot = get_robot(name)
    back = load_robot(save_robot(robot, tmp_path / f"{name}.json"))
    np.testing.assert_array_equal(back.positions, robot.positions)
    np.testing.assert_array_equal(back.edges, robot.edges)
    assert back.limits == robot.limits and back.name == robot.name


def _mutate(**changes):
    data = json.loads(json.dumps(ISSUE_EXAMPLE))
    for key, value in changes.items():
        if key.startswith("actuator."):
            data["actuator"][key.split(".")[1]] = value
        elif value is _DELETE:
            del data[key]
        else:
            data[key] = value
    return data


_DELETE = object()

BAD_FILES = [
    ("not json", "{vertices: ", "not valid JSON (line 1"),
    ("top-level list", [1, 2], "expected a JSON object"),
    ("missing vertices", _mutate(vertices=_DELETE), "missing field 'vertices'"),
    ("missing actuator", _mutate(actuator=_DELETE), "missing field 'actuator'"),
    ("unknown field", {**ISSUE_EXAMPLE, "vertexes": []}, "unknown field 'vertexes'"),
    (
        "vertex not a triple",
        _mutate(vertices=[[0, 0, 0], [1, 0], [0, 1, 0], [0, 0, 1]]),
        "vertices[1]: expected a list of 3",
    ),
    (
        "string coordinate",
        _mutate(vertices=[[0, 0, 0], [1, "a", 0], [0, 1, 0], [0, 0, 1]]),
        "vertices[1][1]: expected a number",
    ),
    (
        "NaN coordinate",
        '{"vertices": [[0,0,0],[NaN,0,0],[0,1,0],[0,0,1]], "edges": [[0,1],[0,2],[0,3],[1,2],[1,3],[2,3]],'
        ' "actuator": {"min_length": 0.5, "max_length": 2, "diameter": 0.05}}',
        "vertices[1][0]: coordinate is not finite",
    ),
    (
        "infinite coordinate",
        '{"vertices": [[0,0,0],[1,0,0],[0,1,Infinity],[0,0,1]], "edges": [[0,1],[0,2],[0,3],[1,2],[1,3],[2,3]],'
        ' "actuator": {"min_length": 0.5, "max_length": 2, "diameter": 0.05}}',
        "vertices[2][2]: coordinate is not finite",
    ),
    (
        "edge to missing vertex",
        _mutate(edges=[[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 7]]),
        "edges[5]: vertex 7 does not exist",
    ),
    (
        "negative index",
        _mutate(edges=[[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, -1]]),
        "edges[5]: vertex -1 does not exist",
    ),
    (
        "float index",
        _mutate(edges=[[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3.5]]),
        "edges[5][1]: vertex index must be an integer",
    ),
    ("self loop", _mutate(edges=[[0, 1], [0, 2], [0, 3], [1, 2], [1, 1], [2, 3]]), "edges[4]: self loop at vertex 1"),
    (
        "duplicate reversed",
        _mutate(edges=[[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [3, 1]]),
        "edges[5]: duplicate of edges[4]",
    ),
    (
        "isolated vertex",
        _mutate(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [5, 5, 5]]),
        "vertices[4]: isolated vertex",
    ),
    ("no edges", _mutate(edges=[]), "at least one actuator"),
    ("min >= max", _mutate(**{"actuator.min_length": 2.0}), "min_length (2.0) must be < max_length (2.0)"),
    ("negative diameter", _mutate(**{"actuator.diameter": -0.1}), "actuator.diameter: must be >= 0"),
    ("string limit", _mutate(**{"actuator.max_length": "2"}), 'actuator.max_length: expected a number, got "2"'),
    (
        "missing limit",
        {**ISSUE_EXAMPLE, "actuator": {"min_length": 0.5, "max_length": 2.0}},
        "actuator: missing field 'diameter'",
    ),
    ("masses wrong length", {**ISSUE_EXAMPLE, "masses": [1, 2]}, "masses: expected 4 values"),
    ("negative mass", {**ISSUE_EXAMPLE, "masses": [1, 1, -1, 1]}, "masses[2]: must be a positive"),
    ("name not a string", {**ISSUE_EXAMPLE, "name": 3}, "name: expected a non-empty string"),
    ("negative actuator mass", _mutate(**{"actuator.mass": -1.0}), "actuator.mass: must be a finite number >= 0"),
    ("zero stiffness", _mutate(**{"actuator.stiffness": 0}), "actuator.stiffness: must be a positive"),
    ("string force limit", _mutate(**{"actuator.max_tension": "9"}), "actuator.max_tension: expected a number"),
    ("negative compression", _mutate(**{"actuator.max_compression": -5}), "max_compression: must be a positive"),
]


@pytest.mark.parametrize(("case", "data", "message"), BAD_FILES, ids=[c[0] for c in BAD_FILES])
def test_bad_file_gives_one_clear_error(tmp_path: Path, case: str, data: object, message: str) -> None:
    path = _write(tmp_path, data)
    with pytest.raises(RobotFileError) as err:
        load_robot(path)
    text = str(err.value)
    assert text.startswith(str(path)), text
    assert message in text, text
    assert "\n" not in text


def test_missing_file_and_unknown_name(tmp_path: Path) -> None:
    with pytest.raises(RobotFileError, match="no such file"):
        load_robot(tmp_path / "nope.json")
    with pytest.raises(RobotFileError, match="no such file"):
        resolve_robot(str(tmp_path / "nope.json"))
    with pytest.raises(Exception, match="unknown robot 'pyramid35'"):
        resolve_robot("pyramid35")


def test_infeasible_start_names_the_actuators(tmp_path: Path) -> None:
    data = _mutate(**{"actuator.max_length": 0.99})
    robot = load_robot(_write(tmp_path, data))  # loads: feasibility is checked where a start is required
    with pytest.raises(InfeasibleStartError) as err:
        check_length_limits(robot)
    assert "outside [0.5, 0.99] m" in str(err.value) and "0 (0-1: 1 m)" in str(err.value)
