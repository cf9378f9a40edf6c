"""Fuzzing the robot loader: any JSON value, and mutations of a valid file, either load
or raise a RobotFileError; nothing else escapes."""

from __future__ import annotations

import json
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from larkit.errors import RobotFileError
from larkit.robot_io import load_robot

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-10, 10)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=5),
    max_leaves=25,
)

VALID = {
    "vertices": [[0, 0, 0], [1, 0, 0], [0.5, 0.866, 0], [0.5, 0.289, 0.816]],
    "edges": [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]],
    "actuator": {"min_length": 0.5, "max_length": 2.0, "diameter": 0.05},
}


def _load(tmp: Path, text: str | bytes) -> None:
    p = tmp / "fuzz.json"
    p.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8", "surrogatepass"))
    try:
        load_robot(p)
    except RobotFileError as exc:
        assert str(exc).startswith(str(p)) and "\n" not in str(exc)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(value=json_values)
def test_any_json_value(tmp_path: Path, value: object) -> None:
    _load(tmp_path, json.dumps(value))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(["vertices", "edges", "actuator", "masses", "name"]), value=json_values)
def test_one_field_replaced(tmp_path: Path, key: str, value: object) -> None:
    _load(tmp_path, json.dumps({**VALID, key: value}))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=200))
def test_arbitrary_bytes(tmp_path: Path, data: bytes) -> None:
    _load(tmp_path, data)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(0, 200))
def test_truncated_valid_file(tmp_path: Path, cut: int) -> None:
    _load(tmp_path, json.dumps(VALID)[:cut])
