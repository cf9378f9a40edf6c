"""Compiled kernels (larkit.kernels) against the numpy reference they replace.

Each kernel is compared with the reference path (``kernels.use_jit(False)``) on seeded
random inputs and on the hand-made segment cases (parallel, degenerate, crossing,
touching), equal to 1e-12; the kernel's gradient also against central differences; and
a short locomotion and morph run give the same steps, rolls, iterations and distances
with the kernels on and off.
"""

from __future__ import annotations

import numpy as np
import pytest

from larkit import kernels
from larkit.constraints import ConstraintOptions, evaluate_constraints
from larkit.constraints.broadphase import candidate_pairs
from larkit.constraints.clearance import clearance_block, pair_block
from larkit.constraints.segments import _segment_distance_numpy, segment_distance
from larkit.robots import get_robot, octet_lattice
from larkit.step.certify import certify_segment

pytestmark = pytest.mark.skipif(not kernels.available(), reason="numba not installed")

from test_segments import CASES  # noqa: E402


def _segs(rng: np.random.Generator, k: int) -> list[np.ndarray]:
    """Random pairs with a share of hard cases: parallel, collinear, points, crossing."""
    p = rng.normal(size=(k, 3))
    q = p + rng.normal(size=(k, 3))
    r = rng.normal(size=(k, 3))
    w = r + rng.normal(size=(k, 3))
    j = np.arange(k)
    par = j % 7 == 1  # parallel, offset
    w[par] = r[par] + rng.uniform(-2, 2, size=(par.sum(), 1)) * (q[par] - p[par])
    col = j % 7 == 2  # collinear (overlapping or not)
    r[col] = p[col] + rng.uniform(-1, 2, size=(col.sum(), 1)) * (q[col] - p[col])
    w[col] = p[col] + rng.uniform(-1, 2, size=(col.sum(), 1)) * (q[col] - p[col])
    pt = j % 7 == 3  # first a point
    q[pt] = p[pt]
    pt2 = j % 7 == 4  # both points
    q[pt2], w[pt2] = p[pt2], r[pt2]
    cr = j % 7 == 5  # crossing: the second passes through an interior point of the first
    mid = p[cr] + rng.uniform(0.1, 0.9, size=(cr.sum(), 1)) * (q[cr] - p[cr])
    dirn = rng.normal(size=(cr.sum(), 3))
    r[cr] = mid - 0.5 * dirn
    w[cr] = mid + 0.7 * dirn
    return [p, q, r, w]


def _hand_made() -> list[np.ndarray]:
    rows = [[np.asarray(v, float) for v in c[:4]] for c in CASES.values()]
    rows += [[c[1], c[0], c[3], c[2]] for c in rows] + [[c[2], c[3], c[0], c[1]] for c in rows]
    return [np.stack([row[i] for row in rows]) for i in range(4)]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_segment_distance_equals_the_reference(seed: int) -> None:
    args = _segs(np.random.default_rng(seed), 2000) if seed < 2 else _hand_made()
    ref = _segment_distance_numpy(*args)
    with kernels.use_jit(True):
        assert kernels.enabled()
        got = segment_distance(*args)
    for name in ("distance", "s", "t"):
        np.testing.assert_allclose(getattr(got, name), getattr(ref, name), rtol=0, atol=1e-12, err_msg=name)
    # The normal is the closest points' difference over its length: its round-off is a few
    # ulps of the coordinates divided by the distance, so where segments touch or cross
    # (distance ~1e-16, round-off of 0) it is noise in both paths, a unit vector either way.
    dn = np.abs(got.normal - ref.normal).max(axis=1)
    far = ref.distance >= 1e-3
    assert far.sum() > 0.6 * far.size
    assert dn[far].max() <= 1e-12
    assert (dn * ref.distance).max() <= 1e-13
    assert np.all(np.isfinite(got.normal)) and np.allclose(np.linalg.norm(got.normal, axis=1), 1.0)
    with kernels.use_jit(False):
        assert not kernels.enabled()
        again = segment_distance(*args)
    assert np.array_equal(again.distance, ref.distance)  # the switch selects the reference


def test_kernel_gradient_against_finite_differences() -> None:
    rng = np.random.default_rng(5)
    p, q, r, w = (rng.normal(size=(300, 3)) for _ in range(4))
    with kernels.use_jit(True):
        sd = segment_distance(p, q, r, w)
        X = np.concatenate([p, q, r, w], axis=1)
        fd = np.zeros_like(X)
        h = 1e-6
        for j in range(12):
            Xp, Xm = X.copy(), X.copy()
            Xp[:, j] += h
            Xm[:, j] -= h
            dp = segment_distance(*np.split(Xp, 4, axis=1)).distance
            dm = segment_distance(*np.split(Xm, 4, axis=1)).distance
            fd[:, j] = (dp - dm) / (2 * h)
    # a generic pair has a unique smooth minimiser; skip pairs at a kink (switch of the
    # active side within the difference step) by checking the smooth majority tightly
    err = np.abs(fd - sd.gradient()).max(axis=1)
    assert np.median(err) < 1e-8
    assert np.mean(err < 1e-6) > 0.97


def _moved(robot, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return robot.positions + 0.03 * rng.normal(size=robot.positions.shape)


@pytest.mark.parametrize(("name", "method"), [("pyramid34", "all"), ("octet-3x3x3", "tree"), ("octet-3x3x3", "verlet")])
def test_broad_phase_bounds_equal_the_reference(name: str, method: str) -> None:
    robot = get_robot(name) if name == "pyramid34" else octet_lattice(3, 3, 3)
    for seed in range(3):
        x = _moved(robot, seed)
        for thr in (0.05, 0.2, 0.6):
            with kernels.use_jit(False):
                ref = candidate_pairs(x, robot.edges, thr, method=method)
            with kernels.use_jit(True):
                got = candidate_pairs(x, robot.edges, thr, method=method)
            assert np.array_equal(got, ref), (name, method, seed, thr)


def test_pair_block_and_evaluate_constraints_equal_the_reference() -> None:
    robot = get_robot("pyramid34")
    d = robot.limits.diameter
    for seed in range(4):
        x = _moved(robot, seed)
        pairs = candidate_pairs(x, robot.edges, np.inf)
        with kernels.use_jit(False):
            ref = pair_block(x, robot.edges, pairs, d, 0.3)
            ref_all = clearance_block(x, robot.edges, d, 0.3)
            cs_ref = evaluate_constraints(robot, x, ConstraintOptions(), within=0.2)
        with kernels.use_jit(True):
            got = pair_block(x, robot.edges, pairs, d, 0.3)
            got_all = clearance_block(x, robot.edges, d, 0.3)
            cs = evaluate_constraints(robot, x, ConstraintOptions(), within=0.2)
        for a, b in ((got, ref), (got_all, ref_all)):
            assert np.array_equal(a.members, b.members) and np.array_equal(a.cols, b.cols)
            np.testing.assert_allclose(a.values, b.values, rtol=0, atol=1e-12)
            np.testing.assert_allclose(a.vals, b.vals, rtol=0, atol=1e-12)
        assert np.array_equal(cs.kind, cs_ref.kind) and np.array_equal(cs.members, cs_ref.members)
        np.testing.assert_allclose(cs.values, cs_ref.values, rtol=0, atol=1e-12)
        np.testing.assert_allclose(cs.jacobian.toarray(), cs_ref.jacobian.toarray(), rtol=0, atol=1e-12)


def test_certification_equals_the_reference() -> None:
    robot = get_robot("pyramid34")
    rng = np.random.default_rng(11)
    for _ in range(6):
        p0 = _moved(robot, int(rng.integers(1 << 30)))
        p1 = p0 + 0.05 * rng.normal(size=p0.shape)
        cand = evaluate_constraints(robot, p0, ConstraintOptions(), within=0.3)
        out = []
        for flag in (False, True):
            with kernels.use_jit(flag):
                out.append(certify_segment(robot, p0, p1, cand, within=0.3, terrain=None, ground=True, clearance=True))
        ref, got = out
        assert got.ok == ref.ok and got.uncovered == ref.uncovered
        assert np.array_equal(got.failing, ref.failing)
        np.testing.assert_allclose(got.worst_t, ref.worst_t, rtol=0, atol=1e-12)
        assert got.min_distance == pytest.approx(ref.min_distance, abs=1e-12)
        for k in ref.minima:
            assert got.minima[k] == pytest.approx(ref.minima[k], abs=1e-12)


def _loco(tmp, flag: bool):  # a short locomotion run (as tests/test_locomotion.py's)
    from larkit.locomotion.controller import LocomotionOptions
    from larkit.locomotion.paths import WaypointPath
    from larkit.locomotion.rundir import FILES, run_locomotion
    from larkit.trajectory import load_trajectory

    def path(com: np.ndarray) -> WaypointPath:
        return WaypointPath("short", com[:2] + np.array([[0.25, 0.0], [0.25, 0.2]]), com[:2].copy())

    with kernels.use_jit(flag):
        s = run_locomotion(
            get_robot("octet-1x1x1"), path, LocomotionOptions(speed=0.1, max_steps=200), tmp, figures=False
        )
    return s, load_trajectory(tmp / FILES["trajectory"])


def test_short_locomotion_is_the_same_with_and_without_kernels(tmp_path) -> None:
    (s0, t0), (s1, t1) = _loco(tmp_path / "ref", False), _loco(tmp_path / "jit", True)
    assert s0["check_ok"] and s0["waypoints_reached"] == s0["waypoints_total"]
    for key in ("steps", "rolls", "roll_steps", "recoveries", "recovery_steps", "waypoints_reached", "check_ok"):
        assert s1[key] == s0[key], key
    assert s1["com_path_rms_error_m"] == pytest.approx(s0["com_path_rms_error_m"], rel=1e-9)
    assert t1.positions.shape == t0.positions.shape
    np.testing.assert_allclose(t1.positions, t0.positions, rtol=0, atol=1e-9)


def test_short_morph_is_the_same_with_and_without_kernels(tmp_path) -> None:
    from larkit.morphing.morph import MorphOptions
    from larkit.morphing.rundir import run_morph

    out = []
    for flag in (False, True):
        with kernels.use_jit(flag):
            out.append(
                run_morph(
                    get_robot("pyramid34"),
                    "cube",
                    MorphOptions(iterations=15),
                    tmp_path / str(flag),
                    n_points=300,
                    figures=False,
                )
            )
    s0, s1 = out
    assert s1["iterations"] == s0["iterations"] and s1["stop_reason"] == s0["stop_reason"]
    for key in ("chamfer_distance", "energy_final", "max_constraint_violation"):
        assert s1[key] == pytest.approx(s0[key], rel=1e-9, abs=1e-12), key


def test_lengths_and_joint_angles_equal_the_reference() -> None:
    from larkit.constraints.angles import angle_block, incident_pairs, joint_angles
    from larkit.constraints.lengths import length_blocks

    robot = get_robot("pyramid34")
    e = robot.edges
    for seed in range(3):
        x = _moved(robot, seed)
        if seed == 2:  # a zero-length actuator and a closed joint (two actuators folded together)
            x[e[0, 1]] = x[e[0, 0]]
        tri = incident_pairs(e)
        out = {}
        for flag in (False, True):
            with kernels.use_jit(flag):
                out[flag] = (length_blocks(x, e, 0.1, 2.0), joint_angles(x, e, tri), angle_block(x, e, 0.2, 0.5))
        (lo0, hi0), th0, ab0 = out[False]
        (lo1, hi1), th1, ab1 = out[True]
        for a, b in ((lo1, lo0), (hi1, hi0), (ab1, ab0)):
            assert np.array_equal(a.members, b.members) and np.array_equal(a.cols, b.cols)
            np.testing.assert_allclose(a.values, b.values, rtol=0, atol=1e-12)
            np.testing.assert_allclose(a.vals, b.vals, rtol=0, atol=1e-12)
        np.testing.assert_allclose(th1, th0, rtol=0, atol=1e-12)
        assert np.all((th1 >= 0) & (th1 <= np.pi))


def test_motion_bounds_equal_the_reference_and_propagate_nan() -> None:
    from larkit.step.certify import motion_bounds
    from larkit.terrain import Slope

    rng = np.random.default_rng(3)
    for terrain in (None, Slope.from_angle(np.radians(5.0))):
        for _ in range(5):
            p0 = rng.normal(size=(40, 3))
            p1 = p0 + 0.1 * rng.normal(size=p0.shape) + rng.normal(size=3)
            with kernels.use_jit(False):
                ref = motion_bounds(p0, p1, terrain)
            with kernels.use_jit(True):
                got = motion_bounds(p0, p1, terrain)
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    p1 = p0.copy()
    p1[7, 1] = np.nan
    with kernels.use_jit(False):
        ref = motion_bounds(p0, p1, None)
    with kernels.use_jit(True):
        got = motion_bounds(p0, p1, None)
    assert np.isnan(ref[0]) and np.array_equal(np.isnan(got), np.isnan(ref))


def test_importing_larkit_does_not_import_numba() -> None:
    import subprocess
    import sys

    code = (
        "import sys, larkit, larkit.constraints, larkit.step, larkit.kernels; "
        "print('numba' in sys.modules, larkit.kernels.enabled())"
    )
    for jit, want in (("1", "False True"), ("0", "False False"), ("", "False False")):  # off by default
        env = {"LARKIT_JIT": jit, "PATH": "/usr/bin:/bin"}
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
        assert out.stdout.split() == want.split(), out.stdout
