"""The sound guard (issue 21): sigma(H) and the robot's own sigma(R) kept above the floor.

Every check computes the singular values itself: a dense rigidity matrix built here from
the edge list and numpy's SVD, sharing no code with :mod:`larkit.step.sigma`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from larkit.locomotion.controller import LocomotionOptions
from larkit.locomotion.paths import WaypointPath, resolve_path
from larkit.locomotion.rundir import FILES, run_locomotion
from larkit.robots import get_robot
from larkit.step import StepOptions, next_config
from larkit.step import sigma as S
from larkit.trajectory import load_trajectory


def dense_R(p: np.ndarray, edges: np.ndarray) -> np.ndarray:
    n = p.shape[0]
    R = np.zeros((len(edges), 3 * n))
    for k, (i, j) in enumerate(edges):
        d = (p[i] - p[j]) / np.linalg.norm(p[i] - p[j])
        R[k, 3 * i : 3 * i + 3] = d
        R[k, 3 * j : 3 * j + 3] = -d
    return R


def own_sigmas(p: np.ndarray, edges: np.ndarray, contacts: np.ndarray) -> tuple[float, float]:
    """(sigma_min of [R; C], (3n-6)-th singular value of R), numpy SVD of dense matrices."""
    n = p.shape[0]
    R = dense_R(p, edges)
    C = np.zeros((3 * len(contacts), 3 * n))
    for r, v in enumerate(contacts):
        C[3 * r : 3 * r + 3, 3 * v : 3 * v + 3] = np.eye(3)
    s_all = np.linalg.svd(np.vstack([R, C]), compute_uv=False)
    sH = s_all[3 * n - 1] if s_all.size >= 3 * n else 0.0
    sR = np.linalg.svd(R, compute_uv=False)[3 * n - 7]
    return float(sH), float(sR)


def _random_framework(rng: np.random.Generator, n: int = 9, k: int = 5):
    p = rng.standard_normal((n, 3))
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    edges = {tuple(sorted((i, int(j)))) for i in range(n) for j in np.argsort(d[i])[1 : k + 1]}
    return p, np.array(sorted(edges))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("dense", [True, False])
def test_rigidity_sigma_matches_numpy_and_its_gradient_finite_differences(seed, dense, monkeypatch):
    if not dense:
        monkeypatch.setattr(S, "DENSE_SVD_MAX", 0)  # force the sparse eigensolver path
    rng = np.random.default_rng(seed)
    p, edges = _random_framework(rng)
    R = sp.csr_matrix(dense_R(p, edges))
    sig, u, v = S.rigidity_sigma(p, R)
    expect = np.linalg.svd(dense_R(p, edges), compute_uv=False)[3 * len(p) - 7]
    assert sig == pytest.approx(expect, rel=1e-7, abs=1e-10)
    if expect < 1e-6:
        return
    g = S.sigma_min_gradient(p, edges, u, v)
    h = 1e-6
    fd = np.zeros(p.size)
    for c in range(p.size):
        e = np.zeros(p.size)
        e[c] = h
        sp_ = np.linalg.svd(dense_R(p + e.reshape(p.shape), edges), compute_uv=False)[3 * len(p) - 7]
        sm_ = np.linalg.svd(dense_R(p - e.reshape(p.shape), edges), compute_uv=False)[3 * len(p) - 7]
        fd[c] = (sp_ - sm_) / (2 * h)
    assert np.allclose(g, fd, atol=1e-5 * max(1.0, np.abs(fd).max()))


def test_rigidity_sigma_is_zero_for_a_mechanism():
    # a square with no diagonal, in 3D: a flex beyond the rigid motions
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]])
    edges = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
    assert S.rigidity_sigma(p, sp.csr_matrix(dense_R(p, edges)))[0] == 0.0


def test_guarded_step_ends_above_both_floors():
    """Steps pushed toward lower rigidity end with both sigmas at or above the floor."""
    from larkit.objectives import Tracking

    robot = get_robot("octet-1x1x1")
    rng = np.random.default_rng(3)
    p0 = robot.positions
    contacts = np.flatnonzero(p0[:, 2] <= p0[:, 2].min() + 1e-9)
    sH0, sR0 = own_sigmas(p0, robot.edges, contacts)
    floor = 0.97 * min(sH0, sR0)
    n = robot.n_vertices
    A = sp.csr_matrix(
        (
            np.ones(3 * len(contacts)),
            (np.arange(3 * len(contacts)), (3 * contacts[:, None] + np.arange(3)).reshape(-1)),
        ),
        shape=(3 * len(contacts), 3 * n),
    )
    bound = 0
    for _ in range(5):
        target = rng.standard_normal(3 * n)
        free = Tracking(target)
        off = next_config(robot, p0, free, 0.1, A_eq=A, options=StepOptions(certify="off"))
        on = next_config(
            robot,
            p0,
            free,
            0.1,
            A_eq=A,
            options=StepOptions(certify="off", min_singular_value=floor, keep_singular_value=True),
        )
        assert on.ok
        sH, sR = own_sigmas(on.positions, robot.edges, contacts)
        assert sH >= floor and sR >= floor
        if off.ok and min(own_sigmas(off.positions, robot.edges, contacts)) < floor:
            bound += 1
    assert bound >= 1  # the guard changed at least one step: the test can fail


def _check_run_frames(out: Path, robot, floor: float) -> np.ndarray:
    traj = load_trajectory(out / FILES["trajectory"])
    lows = []
    for k in range(traj.n_frames):
        sH, sR = own_sigmas(traj.positions[k], robot.edges, np.flatnonzero(traj.contacts[k]))
        # sigma(R) does not depend on the contacts, and a roll is a rigid motion: it holds at
        # EVERY frame. sigma(H) is checked at every pose the robot stands in: a frame followed
        # by a roll frame (the commanded step's end with the CoM outside the support, or a roll
        # between two others) is a pose of a fall, not in static equilibrium, and H's contact
        # rows there do not hold it (docs/soundness.md).
        tipping = k + 1 < traj.n_frames and bool(traj.rolled[k + 1])
        assert sR >= floor, f"frame {k}: sigma(R) {sR:.4g} < {floor}"
        if not tipping:
            assert sH >= floor, f"frame {k}: sigma(H) {sH:.4g} < {floor}"
        assert traj.extra["sigma_min"][k] == pytest.approx(sH, rel=1e-6)
        assert traj.extra["sigma_rigidity"][k] == pytest.approx(sR, rel=1e-6)
        lows.append(sR if tipping else min(sH, sR))
    return np.array(lows)


def test_guarded_run_never_goes_below_its_floor_with_rolls(tmp_path):
    robot = get_robot("octet-1x1x1")

    def path(com: np.ndarray) -> WaypointPath:
        return WaypointPath("roll", com[None, :2] + np.array([[1.0, 0.0]]), com[:2].copy())

    floor = 0.05
    s = run_locomotion(
        robot, path, LocomotionOptions(speed=0.2, max_steps=150, min_sigma=floor), tmp_path / "on", figures=False
    )
    assert s["rolls"] >= 1, "the path must make the robot roll"
    lows = _check_run_frames(tmp_path / "on", robot, floor)
    assert s["sigma_min_lowest"] == pytest.approx(
        float(np.min(load_trajectory(tmp_path / "on" / FILES["trajectory"]).extra["sigma_min"]))
    )
    assert lows.min() >= floor and s["guards"]["sigma"] == floor


@pytest.mark.slow
def test_pyramid34_min_rate_s_completes_under_the_default_guard_never_below_it(tmp_path):
    """docs/soundness.md: min-rate completes the S under the sound default (583 steps measured)."""
    from larkit.cli.cmd_locomote import DEFAULT_MIN_SIGMA

    robot = get_robot("pyramid34")
    opts = LocomotionOptions(cost="min-rate", min_sigma=DEFAULT_MIN_SIGMA)
    s = run_locomotion(robot, lambda c: resolve_path("s-curve", c), opts, tmp_path / "s", figures=False)
    assert s["completed"] and s["check_ok"]
    _check_run_frames(tmp_path / "s", robot, DEFAULT_MIN_SIGMA)


@pytest.mark.slow
def test_pyramid34_formation_s_completes_under_the_guard_never_below_it(tmp_path):
    """docs/soundness.md: with the ascent rung (locomotion/sound_recovery.py) the formation S,
    which stalled at the floor without it, completes; every frame checked by its own SVD."""
    robot = get_robot("pyramid34")
    opts = LocomotionOptions(cost="formation", min_sigma=0.002)
    s = run_locomotion(robot, lambda c: resolve_path("s-curve", c), opts, tmp_path / "s", figures=False)
    assert s["completed"] and s["check_ok"]
    assert s["steps_by_cost"].get("sigma", 0) > 0, "the run must have needed the ascent rung"
    lows = _check_run_frames(tmp_path / "s", robot, 0.002)
    assert lows.min() >= 0.002


def test_guarded_morph_keeps_the_robots_own_rigidity(tmp_path):
    """A morph holds no contacts: the guard keeps sigma(R) (own SVD) at or above the floor,
    with the floor set just below the start so that the morph must press against it."""
    from larkit.morphing.morph import MorphOptions
    from larkit.morphing.rundir import FILES as MORPH_FILES
    from larkit.morphing.rundir import run_morph

    robot = get_robot("octet-1x1x1")
    s0 = own_sigmas(robot.positions, robot.edges, np.zeros(0, dtype=int))[1]
    floor = 0.98 * s0
    opts = MorphOptions(iterations=12, min_sigma=floor)
    s = run_morph(robot, "l-shape", opts, tmp_path / "m", n_points=200, figures=False)
    assert s["guards"]["sigma"] == floor
    traj = load_trajectory(tmp_path / "m" / MORPH_FILES["trajectory"])
    sR = [own_sigmas(p, robot.edges, np.zeros(0, dtype=int))[1] for p in traj.positions]
    assert min(sR) >= floor
    off = run_morph(robot, "l-shape", MorphOptions(iterations=12), tmp_path / "off", n_points=200, figures=False)
    t_off = load_trajectory(tmp_path / "off" / MORPH_FILES["trajectory"])
    # unguarded, the same morph goes below that floor: the guard was needed
    assert off["guards"]["sigma"] is None
    assert min(own_sigmas(p, robot.edges, np.zeros(0, dtype=int))[1] for p in t_off.positions) < floor


def test_run_soundness_matches_own_svd_and_the_statics_history(tmp_path):
    from larkit.soundness import run_soundness
    from larkit.statics.history import force_history

    robot = get_robot("octet-1x1x1")

    def path(com: np.ndarray) -> WaypointPath:
        return WaypointPath("short", com[None, :2] + np.array([[0.3, 0.0]]), com[:2].copy())

    run_locomotion(robot, path, LocomotionOptions(speed=0.2, max_steps=20), tmp_path / "r", figures=False)
    traj_path = tmp_path / "r" / FILES["trajectory"]
    got = run_soundness(traj_path)
    traj = load_trajectory(traj_path)
    own = np.array(
        [own_sigmas(p, robot.edges, np.flatnonzero(c)) for p, c in zip(traj.positions, traj.contacts, strict=True)]
    )
    assert got["frames"] == traj.n_frames
    assert got["sigma_h_min"] == pytest.approx(own[:, 0].min(), rel=1e-8)
    assert got["sigma_r_min"] == pytest.approx(own[:, 1].min(), rel=1e-8)
    hist = force_history(traj)
    assert got["peak_force_N"] == pytest.approx(float(np.nanmax(np.abs(hist.axial_force))), rel=1e-6)
