"""The step's own certifier through the compiled kernels (issue 22: mutants of the kernel
calls in ``step/certify.py``, which run only with ``LARKIT_JIT`` on).

On seeded random motions (lengths, clearance, ground on flat, sloped and stepped terrain,
joint angles, a window that may leave rows uncovered) ``certify_segment`` and
``motion_bounds`` with the kernels give the numpy reference's certificate to 1e-12; and
the kernel's certificate is itself checked against brute force (pairwise displacements,
dense sampling with ``evaluate_constraints``), so both paths are tied to an independent
method and not only to each other.
"""

from __future__ import annotations

import numpy as np
import pytest

from larkit import kernels
from larkit.constraints import ConstraintKind, ConstraintOptions, evaluate_constraints
from larkit.model import ActuatorLimits, Robot
from larkit.robots import get_robot
from larkit.step.certify import certify_segment, motion_bounds
from larkit.terrain import Slope, Step

pytestmark = pytest.mark.skipif(not kernels.available(), reason="numba not installed")

TERRAINS = {
    "none": None,
    "slope": Slope.from_angle(0.2, (1.0, 0.5)),
    "step": Step(height_m=0.1, position=0.3, ramp=0.02),
}


def both(fn, *args, **kw):
    """``fn(*args, **kw)`` with the numpy reference, then with the kernels."""
    out = []
    for flag in (False, True):
        with kernels.use_jit(flag):
            assert kernels.enabled() is flag
            out.append(fn(*args, **kw))
    return out


def assert_same_certificate(got, ref) -> None:
    assert got.ok == ref.ok and got.uncovered == ref.uncovered
    assert np.array_equal(got.failing, ref.failing) and got.failing.dtype == np.int64
    np.testing.assert_allclose(got.worst_t, ref.worst_t, rtol=0, atol=1e-12)
    assert set(got.minima) == set(ref.minima)
    for k in ref.minima:
        assert got.minima[k] == pytest.approx(ref.minima[k], abs=1e-12), k
    if np.isnan(ref.min_distance):
        assert np.isnan(got.min_distance)
    else:
        assert got.min_distance == pytest.approx(ref.min_distance, abs=1e-12)


def sampled_minima(robot: Robot, p0, p1, opts: ConstraintOptions, samples: int = 41) -> dict[int, float]:
    """Per constraint kind, the smallest value over dense samples of ``p0 -> p1``."""
    low: dict[int, float] = {}
    for t in np.linspace(0.0, 1.0, samples):
        cs = evaluate_constraints(robot, p0 + t * (p1 - p0), opts)
        for k in np.unique(cs.kind):
            low[int(k)] = min(low.get(int(k), np.inf), float(cs.values[cs.kind == k].min()))
    return low


@pytest.mark.parametrize("seed", range(6))
def test_motion_bounds_with_kernels_equal_reference_and_brute_force(seed: int) -> None:
    """``(rel, ground)`` with the kernels: equal to the reference for each terrain (the
    kernel gets the terrain's Lipschitz constant), ``rel`` at or above every pairwise
    relative displacement and within sqrt(3) of the largest, ``ground`` equal to the brute
    force ``max |dz| + Lip |dxy|`` over the vertices."""
    rng = np.random.default_rng(100 + seed)
    p0 = rng.normal(size=(9, 3))
    d = rng.normal(scale=0.3, size=(9, 3))
    p1 = p0 + d
    pair = max(np.linalg.norm(d[i] - d[j]) for i in range(9) for j in range(9))
    for name, terrain in TERRAINS.items():
        ref, got = both(motion_bounds, p0, p1, terrain)
        assert isinstance(got[0], float) and isinstance(got[1], float)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12, err_msg=name)
        lip = 0.0 if terrain is None else terrain.lipschitz
        assert got[1] == pytest.approx(np.max(np.abs(d[:, 2]) + lip * np.linalg.norm(d[:, :2], axis=1)), rel=1e-12)
        assert pair <= got[0] + 1e-12 <= np.sqrt(3.0) * pair + 2e-12


def tetra() -> Robot:
    p = np.array([[0.0, 0.0, 0.15], [1.0, 0.0, 0.15], [0.5, 0.9, 0.15], [0.5, 0.3, 0.9]])
    e = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    return Robot("tetra", p, e, ActuatorLimits(min_length=0.3, max_length=1.6, diameter=0.02, min_angle=0.2))


def vee() -> Robot:
    """Two actuators at joint 0, 0.46 rad apart (minimum 0.3 rad): joint 2 swings across."""
    p = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [2.0, 1.0, 0.5]])
    return Robot("vee", p, np.array([[0, 1], [0, 2]]), ActuatorLimits(0.05, 5.0, diameter=0.02, min_angle=0.3))


def motions(seed: int):
    """Seeded random motions ``(robot, p0, p1)``: the tetrahedron, three bars, the vee."""
    rng = np.random.default_rng(seed)
    for robot, scale in ((tetra(), 0.45), (bars(), 0.35), (vee(), 0.1)):
        p0 = robot.positions.copy()
        p1 = p0 + rng.normal(scale=scale, size=p0.shape)
        if robot.name == "vee":
            p1[2, 1] -= 2.0 * rng.uniform()  # through the closed angle or not
        yield robot, p0, p1


def bars() -> Robot:
    """Three actuators sharing no joint (clearance rows), 0.3 m apart in height."""
    p = np.array(
        [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.5, -0.5, 1.3], [0.5, 0.5, 1.3], [0.2, -0.4, 0.7], [0.7, 0.4, 0.7]]
    )
    return Robot("bars", p, np.array([[0, 1], [2, 3], [4, 5]]), ActuatorLimits(0.05, 5.0, diameter=0.05))


@pytest.mark.parametrize("terrain", list(TERRAINS))
@pytest.mark.parametrize("seed", range(3))
def test_certify_segment_with_kernels_equals_reference_and_sampling(seed: int, terrain: str) -> None:
    """Random motions of the tetrahedron (angles on) and of three bars (clearance): the
    kernels' certificate is the reference's; every certified minimum is at or below the
    sampled one; a motion is certified only when sampling finds no violation, and one
    sampling finds violated is refused."""
    opts = ConstraintOptions(terrain=TERRAINS[terrain])
    for robot, p0, p1 in motions(seed):
        cand = evaluate_constraints(robot, p0, opts, within=np.inf)
        kw = {"within": np.inf, "terrain": opts.terrain, "ground": True, "clearance": True}
        kw["min_angle"] = robot.limits.min_angle
        ref, got = both(certify_segment, robot, p0, p1, cand, **kw)
        assert_same_certificate(got, ref)
        low = sampled_minima(robot, p0, p1, opts)
        for k, v in got.minima.items():
            assert v <= low.get(int(k), np.inf) + 1e-12, k
        if got.ok:
            assert min(low.values()) >= -1e-9
        if min(low.values()) < -1e-9:
            assert not got.ok and got.failing.size
        # The candidates' end values (values1) do not change the kernels' certificate.
        g1 = evaluate_constraints(robot, p1, opts, within=np.inf).values
        with kernels.use_jit(True):
            again = certify_segment(robot, p0, p1, cand, **kw, values1=g1)
        assert_same_certificate(again, got)


def test_seeded_kernel_motions_include_failures_of_each_class() -> None:
    """The premise of the test above: its motions fail lengths, clearance, ground and
    angles somewhere, and some motions pass."""
    seen: set[int] = set()
    oks = []
    for terrain in TERRAINS:
        for seed in range(3):
            opts = ConstraintOptions(terrain=TERRAINS[terrain])
            for robot, p0, p1 in motions(seed):
                cand = evaluate_constraints(robot, p0, opts, within=np.inf)
                with kernels.use_jit(True):
                    cert = certify_segment(
                        robot, p0, p1, cand, within=np.inf, terrain=opts.terrain, ground=True, clearance=True,
                        min_angle=robot.limits.min_angle,
                    )  # fmt: skip
                oks.append(cert.ok)
                seen |= {int(k) for k in cand.kind[cert.failing]}
    assert any(oks) and not all(oks)
    want = {ConstraintKind.MIN_LENGTH, ConstraintKind.CLEARANCE, ConstraintKind.GROUND, ConstraintKind.ANGLE}
    assert {int(k) for k in want} <= seen


@pytest.mark.parametrize("seed", range(4))
def test_pyramid_with_a_window_with_kernels(seed: int) -> None:
    """pyramid34 (many clearance pairs) with a 0.1 m window: moves small and large, the
    latter outgrowing the window (uncovered): kernels equal to the reference, and a motion
    larger than the window is never certified."""
    robot = get_robot("pyramid34")
    rng = np.random.default_rng(40 + seed)
    p0 = robot.positions + 0.03 * rng.normal(size=robot.positions.shape)
    opts = ConstraintOptions()
    cand = evaluate_constraints(robot, p0, opts, within=0.1)
    for scale in (0.01, 0.2):
        p1 = p0 + scale * rng.normal(size=p0.shape)
        kw = {"within": 0.1, "terrain": None, "ground": True, "clearance": True}
        ref, got = both(certify_segment, robot, p0, p1, cand, **kw)
        assert_same_certificate(got, ref)
        rel = motion_bounds(p0, p1, None)[0]
        if rel > 0.1:
            assert got.uncovered and not got.ok
