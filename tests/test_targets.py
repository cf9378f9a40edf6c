"""Morph targets: built-ins, file formats, uniform sampling, placement, and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from larkit.errors import InputError
from larkit.morphing.projection import closest_points
from larkit.morphing.targets import (
    BUILTIN_TARGETS,
    builtin_mesh,
    load_target,
    mesh_area_centroid,
    place_target,
    sample_surface,
)
from larkit.robots import get_robot


@pytest.mark.parametrize("name", BUILTIN_TARGETS)
def test_builtin_mesh_is_closed_outward_with_known_volume(name: str) -> None:
    v, f = builtin_mesh(name)
    mesh = trimesh.Trimesh(v, f, process=False)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx({"cube": 1.0, "l-shape": 3.0}[name])  # positive: outward
    assert mesh.area == pytest.approx({"cube": 6.0, "l-shape": 14.0}[name])


@pytest.mark.parametrize("name", BUILTIN_TARGETS)
def test_builtin_points_lie_on_the_surface(name: str) -> None:
    q = load_target(name, n_points=3000, seed=3)
    v, f = builtin_mesh(name)
    assert q.shape == (3000, 3)
    assert np.sqrt(closest_points(q, v, f).sqdist).max() < 1e-12


def test_sampling_is_uniform_by_area() -> None:
    # two triangles of areas 0.5 and 3 get points in that ratio (binomial, 6 sigma)
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [3, 0, 1], [0, 2, 1]], float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    n = 40000
    q = sample_surface(v, f, n, np.random.default_rng(0))
    upper = np.count_nonzero(q[:, 2] > 0.5)
    p = 3.0 / 3.5
    assert abs(upper - p * n) < 6 * np.sqrt(n * p * (1 - p))
    # within a triangle: the mean of uniform points is the centroid
    top = q[q[:, 2] > 0.5]
    assert np.allclose(top.mean(axis=0), v[3:].mean(axis=0), atol=0.03)


def test_same_seed_same_points_other_seed_other_points() -> None:
    a = load_target("cube", n_points=500, seed=7)
    assert np.array_equal(a, load_target("cube", n_points=500, seed=7))
    assert not np.array_equal(a, load_target("cube", n_points=500, seed=8))


def _cloud() -> np.ndarray:
    return np.random.default_rng(1).normal(size=(50, 3))


def test_point_cloud_formats_round_trip(tmp_path: Path) -> None:
    q = _cloud()
    np.save(tmp_path / "a.npy", q)
    np.savetxt(tmp_path / "a.xyz", q)
    np.savetxt(tmp_path / "a.csv", q, delimiter=",", header="x,y,z", comments="")
    np.savetxt(tmp_path / "b.csv", np.column_stack([q, np.ones(len(q))]), delimiter=",")  # extra column
    trimesh.PointCloud(q).export(tmp_path / "a.ply")
    for name in ("a.npy", "a.xyz", "a.csv", "b.csv", "a.ply"):
        got = load_target(tmp_path / name)
        assert np.allclose(got, q, atol=1e-12 if name != "a.ply" else 1e-6), name


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply", ".off"])
def test_mesh_files_are_sampled_on_their_surface(tmp_path: Path, suffix: str) -> None:
    box = trimesh.creation.box(extents=[2.0, 1.0, 0.5])
    path = tmp_path / f"box{suffix}"
    box.export(path)
    q = load_target(path, n_points=800, seed=0)
    assert q.shape == (800, 3)
    assert np.sqrt(closest_points(q, box.vertices, box.faces).sqdist).max() < 1e-5


def test_mesh_with_some_zero_area_faces_samples_only_real_faces(tmp_path: Path) -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [2, 0, 0]], float)
    f = np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4], [1, 2, 3]])  # face 2 is collinear (zero area)
    path = tmp_path / "m.obj"
    trimesh.Trimesh(v, f, process=False).export(path)
    q = load_target(path, n_points=500)
    assert np.all(np.isfinite(q))
    assert np.sqrt(closest_points(q, v, f[[0, 1, 3]]).sqdist).max() < 1e-6


@pytest.mark.parametrize(
    ("content", "suffix", "message"),
    [
        (b"", ".xyz", "empty"),
        (b"", ".stl", "empty"),
        (b"1 2 3\n4 5 6\n", ".xyz", "at least 4"),
        (b"1 2 3\n4 5 nan\n7 8 9\n1 1 1\n", ".xyz", "not finite"),
        (b"1 2 3\n4 5 inf\n7 8 9\n1 1 1\n", ".csv", "3 columns"),
        (b"1,2,3\n4,5,inf\n7,8,9\n1,1,1\n", ".csv", "not finite"),
        (b"1 2\n", ".xyz", "3 columns"),
        (b"x y z\n1 2 3\nfoo 2 3\n", ".xyz", "non-numeric"),
        (b"1 1 1\n1 1 1\n1 1 1\n1 1 1\n1 1 1\n", ".xyz", "coincide"),
        (b"\x00\x01garbage that is no mesh at all\xff" * 3, ".stl", ""),
        (b"solid x\nfacet normal 0 0 1\n outer loop\n vertex 0 0 0\n", ".stl", ""),
        (b"\xff\xfe\x00", ".xyz", "text"),
        (b"not numpy", ".npy", ""),
        (b"1 2 3", ".foo", "unknown target format"),
    ],
)
def test_bad_target_files_raise_input_error_naming_the_file(
    tmp_path: Path, content: bytes, suffix: str, message: str
) -> None:
    path = tmp_path / f"bad{suffix}"
    path.write_bytes(content)
    with pytest.raises(InputError) as err:
        load_target(path, n_points=100)
    assert str(path) in str(err.value)
    assert message in str(err.value)


def test_zero_area_mesh_is_rejected(tmp_path: Path) -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], float)
    path = tmp_path / "flat.obj"
    path.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v) + "f 1 2 3\nf 2 3 4\n")
    with pytest.raises(InputError, match="zero area"):
        load_target(path)


def test_bad_npy_arrays(tmp_path: Path) -> None:
    np.save(tmp_path / "shape.npy", np.zeros((10, 2)))
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    np.save(tmp_path / "nan.npy", np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, np.nan]]))
    for name, msg in (("shape.npy", "shape"), ("obj.npy", "obj.npy"), ("nan.npy", "point 3 coordinate z")):
        with pytest.raises(InputError, match=msg):
            load_target(tmp_path / name)


def test_unknown_name_missing_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_target("sphere")
    with pytest.raises(InputError, match="not a file"):
        load_target(tmp_path)
    with pytest.raises(InputError, match="target points"):
        load_target("cube", n_points=2)


def test_default_placement_centres_scales_and_grounds() -> None:
    robot = get_robot("pyramid34")
    q = load_target("l-shape", n_points=1000)
    for scale in (1.0, 0.6):
        p = place_target(q, robot.positions, scale=scale)
        assert p[:, 2].min() == pytest.approx(0.0, abs=1e-12)
        assert np.allclose(p[:, :2].mean(axis=0), robot.positions[:, :2].mean(axis=0))
        diag = np.linalg.norm(np.ptp(p, axis=0))
        assert diag == pytest.approx(scale * np.linalg.norm(np.ptp(robot.positions, axis=0)))
    with pytest.raises(InputError, match="--scale"):
        place_target(q, robot.positions, scale=-1.0)
    with pytest.raises(InputError, match="centre"):
        place_target(q, robot.positions, centre=[np.nan, 0.0])


def test_area_centroid_of_cube() -> None:
    v, f = builtin_mesh("cube")
    assert np.allclose(mesh_area_centroid(v, f), [0.5, 0.5, 0.5])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    data=st.one_of(
        st.binary(max_size=300),
        st.text(alphabet="0123456789.-+eE ,\n\tnaif#xyz", max_size=300).map(lambda s: s.encode()),
    ),
    suffix=st.sampled_from([".xyz", ".csv", ".npy", ".stl", ".obj", ".ply", ".off", ".txt"]),
)
def test_fuzz_loaders_give_points_or_input_error(tmp_path: Path, data: bytes, suffix: str) -> None:
    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(data)
    try:
        q = load_target(path, n_points=50)
    except InputError as exc:
        assert str(path) in str(exc)
        return
    assert q.ndim == 2 and q.shape[1] == 3 and len(q) >= 4 and np.all(np.isfinite(q))
