"""Waypoint paths: the built-in S, CSV / JSON files and their error messages, polyline distance."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from larkit.errors import InputError
from larkit.locomotion.paths import (
    WaypointFileError,
    distance_to_polyline,
    load_waypoints,
    resolve_path,
    s_curve,
)


def test_s_curve_corners_and_placement():
    w = s_curve()
    assert w.shape == (5, 2)
    assert np.array_equal(w, [[3, 0], [3, 1.5], [0, 1.5], [0, 3], [3, 3]])
    path = resolve_path("s-curve", np.array([2.0, 1.0, 0.7]))
    assert np.array_equal(path.waypoints, w + np.array([2.0, 1.0]))
    assert np.array_equal(path.polyline[0], [2.0, 1.0])
    # Consecutive segments are axis-aligned and alternate direction: an S.
    seg = np.diff(path.polyline, axis=0)
    assert np.all((seg == 0).sum(axis=1) == 1)
    with pytest.raises(InputError):
        s_curve(width=-1.0)


def test_csv_with_header_comments_and_extra_columns(tmp_path):
    f = tmp_path / "w.csv"
    f.write_text("# a path\nname, y, x\n\na, 1.5, 2\nb, -1, 0.25  # last\n")
    assert np.array_equal(load_waypoints(f), [[2.0, 1.5], [0.25, -1.0]])
    g = tmp_path / "plain.csv"
    g.write_text("0,0\n1e0, 2\n")
    assert np.array_equal(load_waypoints(g), [[0, 0], [1, 2]])


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("0,0\n1,abc\n", r"line 2 column 2: 'abc' is not a number"),
        ("0,0\n1\n", r"line 2: expected 2 columns"),
        ("0,0\n1,nan\n", r"line 2 column 2: 'nan' is not a finite number"),
        ("x,y\n3,inf\n", r"line 2 column 2: 'inf' is not a finite number"),
        ("# nothing\n\n", r"no waypoints"),
        ("x,y\n", r"no waypoints"),
        ("1,2,3\n", r"line 1: expected 2 columns"),
        ("0,1e300\n", r"exceeds"),
    ],
)
def test_csv_errors_name_file_line_and_column(tmp_path, text, pattern):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(WaypointFileError, match=pattern) as info:
        load_waypoints(f)
    assert str(f) in str(info.value) and "\n" not in str(info.value)


def test_json_forms(tmp_path):
    for text in (
        "[[1, 2], [3.5, -4]]",
        '{"waypoints": [[1, 2], [3.5, -4]]}',
        '[{"x": 1, "y": 2}, {"x": 3.5, "y": -4}]',
    ):
        f = tmp_path / "w.json"
        f.write_text(text)
        assert np.array_equal(load_waypoints(f), [[1, 2], [3.5, -4]])


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ('[[1, 2], [3, "a"]]', r"waypoints\[1\]\[1\]: expected a number"),
        ("[[1, 2], [3]]", r"waypoints\[1\]: expected \[x, y\], got 1 values"),
        ('[{"x": 1}]', r"waypoints\[0\]: missing 'y'"),
        ("[]", r"non-empty list"),
        ('{"points": []}', r"'waypoints'"),
        ("[[1, 2],\n [3, 4", r"line 2 column \d+: invalid JSON"),
        ("[[1, NaN]]", r"waypoints\[0\]\[1\]: 'nan' is not a finite number"),
        ("[[1, true]]", r"expected a number"),
        ("[5]", r"waypoints\[0\]: expected \[x, y\]"),
    ],
)
def test_json_errors(tmp_path, text, pattern):
    f = tmp_path / "bad.json"
    f.write_text(text)
    with pytest.raises(WaypointFileError, match=pattern) as info:
        load_waypoints(f)
    assert str(f) in str(info.value)


def test_file_errors(tmp_path):
    with pytest.raises(WaypointFileError, match="no such file"):
        load_waypoints(tmp_path / "missing.csv")
    (tmp_path / "w.yaml").write_text("- [0, 0]\n")
    with pytest.raises(WaypointFileError, match=r"unknown waypoint file type '\.yaml'"):
        load_waypoints(tmp_path / "w.yaml")
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe0,0\n")
    with pytest.raises(WaypointFileError, match="not UTF-8"):
        load_waypoints(tmp_path / "bin.csv")
    with pytest.raises(WaypointFileError, match="neither a built-in path"):
        resolve_path("zigzag", np.zeros(2))
    f = tmp_path / "abs.csv"
    f.write_text("5,5\n")
    path = resolve_path(str(f), np.array([1.0, 1.0]))
    assert np.array_equal(path.waypoints, [[5, 5]]) and np.array_equal(path.start, [1, 1])


def test_distance_to_polyline_against_dense_sampling():
    rng = np.random.default_rng(3)
    line = rng.normal(size=(6, 2)) * 2
    s = np.linspace(0, 1, 40001)[:, None, None]
    samples = (line[:-1] + s * (line[1:] - line[:-1])).reshape(-1, 2)
    spacing = np.max(np.hypot(*np.diff(line, axis=0).T)) / 40000
    pts = rng.normal(size=(50, 2)) * 3
    d = distance_to_polyline(pts, line)
    brute = np.min(np.hypot(pts[:, None, 0] - samples[None, :, 0], pts[:, None, 1] - samples[None, :, 1]), axis=1)
    assert np.all(np.abs(d - brute) <= spacing)
    assert distance_to_polyline(line, line) == pytest.approx(np.zeros(6), abs=1e-15)
    assert distance_to_polyline(np.array([[3.0, 4.0]]), np.zeros((1, 2)))[0] == pytest.approx(5.0)


_CSV_ALPHABET = "0123456789.,-+eE xyXY#\n\tnaif"


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    text=st.one_of(st.text(alphabet=_CSV_ALPHABET, max_size=80), st.text(max_size=40)),
    suffix=st.sampled_from([".csv", ".json"]),
)
def test_fuzz_loader_returns_waypoints_or_a_clear_error(tmp_path, text, suffix):
    f = tmp_path / f"fuzz{suffix}"
    f.write_text(text, encoding="utf-8")
    try:
        w = load_waypoints(f)
    except WaypointFileError as exc:
        msg = str(exc)
        assert msg.startswith(str(f)) and "\n" not in msg
    else:
        assert w.ndim == 2 and w.shape[1] == 2 and len(w) >= 1 and np.all(np.isfinite(w))


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    data=st.recursive(
        st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
        lambda c: (
            st.lists(c, max_size=4) | st.dictionaries(st.sampled_from(["x", "y", "waypoints", "z"]), c, max_size=3)
        ),
        max_leaves=12,
    )
)
def test_fuzz_json_structures(tmp_path, data):
    f = tmp_path / "fuzz.json"
    f.write_text(json.dumps(data), encoding="utf-8")
    try:
        w = load_waypoints(f)
    except WaypointFileError as exc:
        assert str(exc).startswith(str(f)) and "\n" not in str(exc)
    else:
        assert w.shape[1] == 2 and np.all(np.isfinite(w))
