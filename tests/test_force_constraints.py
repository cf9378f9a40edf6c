"""Forces as constraints of the step (issue 15 items 4 and 5)."""

from __future__ import annotations

import numpy as np
import pytest

from larkit.constraints import ConstraintKind, ConstraintOptions, ForceOptions, evaluate_constraints
from larkit.constraints.forces import FORCE_COMPRESSION, FORCE_FRICTION, FORCE_NORMAL, FORCE_RIGID
from larkit.errors import InputError
from larkit.locomotion.controller import LocomotionOptions
from larkit.locomotion.paths import resolve_path
from larkit.locomotion.rundir import run_locomotion
from larkit.robots import get_robot
from larkit.statics import solve_statics
from larkit.trajectory import load_trajectory
from test_statics import _force_method, _tripod


def _rows(robot, pos, forces: ForceOptions):
    cs = evaluate_constraints(robot, pos, ConstraintOptions(clearance=False, forces=forces))
    rows = cs.of_kind(ConstraintKind.FORCE)
    return cs.values[rows], cs.jacobian[rows].toarray(), cs.members[rows], cs


def test_values_follow_the_statics() -> None:
    robot = _tripod()
    pos = robot.positions.copy()
    pos[3] = [0.2, 0.1, 1.1]
    g, _, mem, cs = _rows(robot, pos, ForceOptions(mu=0.4, contacts=(0, 1, 2)))
    s = solve_statics(robot, pos, [0, 1, 2])
    comp = mem[:, 0] == FORCE_COMPRESSION
    np.testing.assert_allclose(g[comp], 1 + s.axial_force[mem[comp, 1]] / 100.0)
    fr = mem[:, 0] == FORCE_FRICTION
    assert np.count_nonzero(fr) == 3 * 8
    # the inscribed octagon is within the exact cone: the worst facet is no worse than the cone
    f = s.contact_force[[0, 1, 2]]
    Wc = s.weight / 3
    exact = (0.4 * f[:, 2] - np.hypot(f[:, 0], f[:, 1])) / Wc
    for j, v in enumerate((0, 1, 2)):
        facets = g[fr & (mem[:, 1] == v)]
        assert facets.min() <= exact[j] + 1e-12
        assert facets.min() >= exact[j] - 0.4 * f[j, 2] * (1 - np.cos(np.pi / 8)) / Wc - 1e-12
    nrm = mem[:, 0] == FORCE_NORMAL
    np.testing.assert_allclose(g[nrm], f[:, 2] / Wc)
    assert "friction cone at contact vertex 0" in cs.describe(int(cs.of_kind(ConstraintKind.FORCE)[fr][0]))


@pytest.mark.parametrize("seed", range(3))
def test_gradients_against_finite_differences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    robot = get_robot(["octahedron", "braced-cube", "pyramid34"][seed])
    robot = robot.with_limits(max_compression=80.0, max_tension=60.0)
    pos = robot.positions + rng.normal(scale=0.02, size=robot.positions.shape)
    contacts = tuple(int(v) for v in np.sort(np.argsort(pos[:, 2])[: max(3, robot.n_vertices // 4)]))
    opts = ForceOptions(mu=0.5, contacts=contacts)
    _, J, _, _ = _rows(robot, pos, opts)
    v = rng.normal(size=pos.shape)
    h = 1e-6
    gp = _rows(robot, pos + h * v, opts)[0]
    gm = _rows(robot, pos - h * v, opts)[0]
    np.testing.assert_allclose(J @ v.reshape(-1), (gp - gm) / (2 * h), atol=1e-6 * (1 + np.abs(J).max()))


def test_a_flexible_support_is_one_violated_row() -> None:
    tetra = get_robot("tetrahedron")
    g, _, mem, cs = _rows(tetra, tetra.positions, ForceOptions(contacts=(0, 1)))
    assert g.tolist() == [-1.0] and mem[0, 0] == FORCE_RIGID
    assert "not infinitesimally rigid" in cs.describe(int(cs.of_kind(ConstraintKind.FORCE)[0]))


def test_options_are_checked() -> None:
    with pytest.raises(InputError, match="--mu"):
        ForceOptions(mu=-1.0)
    with pytest.raises(InputError, match="8 facets"):
        ForceOptions(facets=6)


def _independent_forces(robot, traj, k):
    """Frame k by the force method of test_statics (not the library's solver)."""
    contacts = np.flatnonzero(traj.contacts[k])
    return _force_method(robot, traj.positions[k], contacts, robot.limits.axial_stiffness), contacts


def _violations(robot, traj, mu):
    worst = []
    for k in range(traj.n_frames):
        (t, r), _ = _independent_forces(robot, traj, k)
        lim = robot.limits
        ratio = max((-t).max() / lim.max_compression, t.max() / lim.max_tension)
        friction = (np.hypot(r[:, 0], r[:, 1]) / (mu * r[:, 2])).max() if (r[:, 2] > 0).all() else np.inf
        worst.append((ratio, friction, r[:, 2].min()))
    return np.array(worst)


def test_a_run_with_force_limits_breaks_none(tmp_path) -> None:
    """15 steps of the S on pyramid34: without the constraints the friction demand passes
    mu = 0.5 near step 11; with them, no frame breaks a limit, by an independent solve."""
    robot = get_robot("pyramid34").with_limits(max_compression=150.0, max_tension=150.0)
    free = LocomotionOptions(max_steps=15)
    held = LocomotionOptions(max_steps=15, force_limits=True, mu=0.5)
    out = {}
    for name, opts in (("free", free), ("held", held)):
        s = run_locomotion(
            robot, lambda com: resolve_path("s-curve", com), opts, tmp_path / name, figures=False, check=True
        )
        out[name] = (s, load_trajectory(tmp_path / name / "trajectory.npz"))
    s_free, t_free = out["free"]
    s_held, t_held = out["held"]
    assert s_held["steps"] == 15 and s_held["check_ok"]
    w_free = _violations(robot, t_free, 0.5)
    w_held = _violations(robot, t_held, 0.5)
    assert w_free[:, 1].max() > 1.0 and not s_free["forces_ok"]  # the test means something
    assert w_held[:, 0].max() <= 1.0 + 1e-6
    assert w_held[:, 1].max() <= 1.0 + 1e-6
    assert w_held[:, 2].min() >= -1e-6
    assert s_held["forces_ok"] and s_held["max_friction_utilisation"] <= 1.0 + 1e-6
    assert t_held.mu == 0.5 and t_held.max_compression == 150.0


def test_morph_with_force_limits_holds_its_feet(tmp_path) -> None:
    """A morph with --force-limits: its ground contacts do not move, and no frame breaks
    the (tight) friction cone, by the independent solve of every frame."""
    from larkit.cli import main

    robot = get_robot("pyramid34").with_limits(max_compression=150.0, max_tension=150.0)
    from larkit.robot_io import save_robot

    rfile = save_robot(robot, tmp_path / "p.json")
    args = ["morph", str(rfile), "--target", "cube", "--iterations", "8", "--force-limits", "--mu", "0.7"]
    assert main([*args, "--out", str(tmp_path / "m"), "--no-figures", "--quiet"]) == 0
    traj = load_trajectory(tmp_path / "m" / "trajectory.npz")
    feet = np.flatnonzero(traj.positions[0, :, 2] < 1e-9)
    np.testing.assert_allclose(traj.positions[:, feet], traj.positions[:1, feet].repeat(traj.n_frames, 0), atol=1e-9)
    for k in range(traj.n_frames):
        t, r = _force_method(robot, traj.positions[k], feet, robot.limits.axial_stiffness)
        assert np.all(np.hypot(r[:, 0], r[:, 1]) <= 0.7 * r[:, 2] + 1e-6)
        assert np.abs(t).max() <= 150.0
    assert traj.mu == 0.7


def test_locomote_cli_flags(tmp_path) -> None:
    import json

    from larkit.cli import main

    out = tmp_path / "l"
    code = main(
        ["locomote", "pyramid34", "--max-steps", "2", "--force-limits", "--mu", "0.6", "--out", str(out), "--quiet"]
    )
    assert code == 1  # two steps do not reach the last waypoint
    s = json.loads((out / "summary.json").read_text())
    assert s["force_limits"] and s["forces"]["mu"] == 0.6 and s["forces_ok"]
    assert {"max_friction_utilisation", "min_normal_force_N", "worst_frame", "worst_actuator"} <= set(s)
    assert main(["locomote", "pyramid34", "--mu", "-1", "--out", str(out), "--quiet"]) == 2


def test_a_tip_is_a_roll_not_a_force_violation() -> None:
    """Unilateral contacts: a pose whose CoM is past the support has no FORCE rows (the
    controller rolls it); pinned, the same pose is held by contacts that pull."""
    robot = get_robot("pyramid34").with_limits(max_compression=1e4, max_tension=1e4)
    pos = robot.positions.copy()
    c = tuple(int(v) for v in np.flatnonzero(pos[:, 2] < 1e-9))
    pos[:, 0] += 2.0 * pos[:, 2]  # CoM past the base triangle's edge (test_statics)
    g, _, mem, _ = _rows(robot, pos, ForceOptions(contacts=c, contact_model="unilateral"))
    assert g.size == 0
    g, _, mem, _ = _rows(robot, pos, ForceOptions(contacts=c))
    assert g.min() < 0 and np.any((mem[:, 0] == FORCE_NORMAL) & (g < 0))
