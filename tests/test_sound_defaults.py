"""The sound defaults (issue 21): locomote, morph, plan and live run guarded unless told not to.

Each check runs a few steps and reads what the run says about itself (summary.json's
``guards``, the recorded sigmas), then computes the recorded sigmas independently (numpy SVD
of a dense matrix built here) where a guarded frame exists.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import larkit
from larkit.cli import main
from larkit.errors import InputError
from larkit.guards import resolve_force_limits, resolve_min_sigma
from larkit.locomotion.rundir import LocomotionTask
from larkit.robots import get_robot
from larkit.tolerances import TOL
from larkit.trajectory import load_trajectory


def _own_sigmas(p: np.ndarray, edges: np.ndarray, contacts: np.ndarray) -> tuple[float, float]:
    n = p.shape[0]
    R = np.zeros((len(edges), 3 * n))
    for k, (i, j) in enumerate(edges):
        d = (p[i] - p[j]) / np.linalg.norm(p[i] - p[j])
        R[k, 3 * i : 3 * i + 3], R[k, 3 * j : 3 * j + 3] = d, -d
    C = np.zeros((3 * len(contacts), 3 * n))
    for r, v in enumerate(contacts):
        C[3 * r : 3 * r + 3, 3 * v : 3 * v + 3] = np.eye(3)
    sH = np.linalg.svd(np.vstack([R, C]), compute_uv=False)[3 * n - 1]
    return float(sH), float(np.linalg.svd(R, compute_uv=False)[3 * n - 7])


def test_resolve_the_defaults():
    assert resolve_min_sigma(TOL.sound_sigma) == TOL.sound_sigma
    assert resolve_min_sigma(0) is None and resolve_min_sigma(None) is None
    for bad in (-1.0, float("nan"), "0.1", True):
        with pytest.raises(InputError, match="min_sigma"):
            resolve_min_sigma(bad)
    assert resolve_force_limits(None, get_robot("pyramid34-forces")) is True
    assert resolve_force_limits(None, get_robot("pyramid34")) is False
    assert resolve_force_limits(False, get_robot("pyramid34-forces")) is False


def test_locomote_cli_is_guarded_by_default_and_off_with_zero(tmp_path: Path):
    for flag, want in (([], TOL.sound_sigma), (["--min-sigma", "0"], None)):
        out = tmp_path / f"run{len(flag)}"
        code = main(
            ["locomote", "octet-1x1x1", "--max-steps", "3", "--no-figures", "--quiet", "--out", str(out), *flag]
        )
        assert code == 1  # the step limit: the run did not reach its last waypoint
        s = json.loads((out / "summary.json").read_text())
        assert s["guards"] == {"sigma": want, "force_limits": False}
        run = json.loads((out / "run.json").read_text())
        assert run["options"]["min_sigma"] == want
        traj = load_trajectory(out / "trajectory.npz")
        if want is None:
            assert "sigma_min" not in traj.extra
            continue
        robot = get_robot("octet-1x1x1")
        for k in range(traj.n_frames):  # every frame's recorded sigmas are its own, and above the floor
            own = _own_sigmas(traj.positions[k], robot.edges, np.flatnonzero(traj.contacts[k]))
            assert traj.extra["sigma_min"][k] == pytest.approx(own[0], rel=1e-9)
            assert traj.extra["sigma_rigidity"][k] == pytest.approx(own[1], rel=1e-9)
            assert min(own) >= TOL.sound_sigma


def test_locomote_cli_no_force_limits_turns_the_default_off(tmp_path: Path):
    out = tmp_path / "r"
    argv = ["locomote", "pyramid34-forces", "--max-steps", "1", "--no-figures", "--quiet", "--out", str(out)]
    main([*argv, "--no-force-limits"])
    assert json.loads((out / "summary.json").read_text())["guards"]["force_limits"] is False
    assert json.loads((out / "run.json").read_text())["options"]["force_limits"] is False


def test_locomote_api_force_limits_on_for_a_robot_with_force_parameters():
    run = larkit.locomote("pyramid34-forces", max_steps=1, check=False)
    assert run.summary["guards"] == {"sigma": TOL.sound_sigma, "force_limits": True}
    assert run.run["options"]["force_limits"] is True
    off = larkit.locomote("pyramid34-forces", max_steps=1, check=False, force_limits=False, min_sigma=0)
    assert off.summary["guards"] == {"sigma": None, "force_limits": False}


def test_an_old_run_folder_resumes_with_the_old_default_off(tmp_path: Path):
    """A run.json written before the guard existed has no min_sigma nor force_limits: off, not the new default."""
    larkit.locomote("octahedron", max_steps=2, out=tmp_path / "r", figures=False, check=False)
    run = json.loads((tmp_path / "r" / "run.json").read_text())
    assert run["options"]["min_sigma"] == TOL.sound_sigma
    for key in ("min_sigma", "force_limits"):
        del run["options"][key]
    task = LocomotionTask.from_run(run, load_trajectory(tmp_path / "r" / "trajectory.npz"))
    assert task.setup.options.min_sigma is None and task.setup.options.force_limits is False


def test_morph_is_guarded_by_default_and_off_with_zero():
    on = larkit.morph("octahedron", target="cube", iterations=2, points=200, check=False)
    assert on.summary["guards"] == {"sigma": TOL.sound_sigma, "force_limits": False}
    off = larkit.morph("octahedron", target="cube", iterations=2, points=200, check=False, min_sigma=0)
    assert off.summary["guards"]["sigma"] is None


def test_plan_is_guarded_by_default(tmp_path: Path):
    from larkit.planning import PlanOptions, SearchOptions

    opts = PlanOptions(search=SearchOptions(max_nodes=2))
    assert opts.locomotion.min_sigma == TOL.sound_sigma
    res = larkit.plan("octahedron", "wall-gap", options=opts)
    assert res.summary()["guards"] == {"sigma": TOL.sound_sigma, "force_limits": False}
    robot = get_robot("octahedron")
    for k in range(res.positions.shape[0]):  # every pose it stands in keeps the floor (own SVD)
        if k + 1 < len(res.rolled) and res.rolled[k + 1]:
            continue  # a pose it tips from
        p = res.positions[k]
        contacts = np.flatnonzero(p[:, 2] - p[:, 2].min() <= TOL.contact_atol)
        assert min(_own_sigmas(p, robot.edges, contacts)) >= TOL.sound_sigma


def test_live_settings_default_to_the_guard():
    from larkit.live.engine import Engine, Settings

    assert Settings().floor == TOL.sound_sigma and Settings(min_sigma=0).floor is None
    with pytest.raises(InputError, match="min_sigma"):
        Settings(min_sigma=-1.0).check()
    e = Engine(get_robot("octahedron"))
    assert e._ctl().options.min_sigma == TOL.sound_sigma
    e.set_goal(0.3, 0.0)
    f = e.step()
    assert f.moved and f.sigma_min is not None and f.sigma_min >= TOL.sound_sigma
    e.set_settings(Settings(min_sigma=0))
    assert e._ctl().options.min_sigma is None


def test_plan_has_force_limits_by_default_for_a_robot_with_force_parameters():
    from larkit.planning import PlanOptions, SearchOptions
    from larkit.planning.primitives import make_controller
    from larkit.scene import get_scene

    scene = get_scene("flat")
    tiny = SearchOptions(max_nodes=1, max_edges=1)
    res = larkit.plan("pyramid34-forces", scene, options=PlanOptions(search=tiny))
    assert res.summary()["guards"] == {"sigma": TOL.sound_sigma, "force_limits": True}
    off = larkit.plan("pyramid34-forces", scene, options=PlanOptions(search=tiny, force_limits=False))
    assert off.summary()["guards"]["force_limits"] is False
    # the edges' steps carry the force rows exactly when the guard says so
    opts = PlanOptions().locomotion
    on_ctl = make_controller(
        get_robot("pyramid34-forces"), scene.terrain, scene.obstacles, replace(opts, force_limits=True)
    )
    off_ctl = make_controller(get_robot("pyramid34-forces"), scene.terrain, scene.obstacles, opts)
    assert on_ctl.constraints.forces is not None and off_ctl.constraints.forces is None


def test_live_has_force_limits_by_default_for_a_robot_with_force_parameters():
    from larkit.live.engine import Engine, Settings
    from larkit.statics import solve_statics

    robot = get_robot("pyramid34-forces")
    e = Engine(robot)
    assert e.force_limits and e._ctl().options.force_limits and e.constraint_options().forces is not None
    assert not Engine(get_robot("octahedron")).force_limits
    com = e.positions[:, :2].mean(axis=0)
    e.set_goal(com[0] + 0.3, com[1])
    f = e.step()
    assert f.moved, f.status
    # the pose it moved to is statically feasible by the statics solved on its own
    from larkit.terrain import contact_vertices

    lim = robot.limits
    st = solve_statics(robot, e.positions, contact_vertices(e.positions, e.terrain))
    assert lim.max_compression is not None and lim.max_tension is not None
    assert (
        -lim.max_compression * (1 + 1e-6)
        <= st.axial_force.min()
        <= st.axial_force.max()
        <= lim.max_tension * (1 + 1e-6)
    )
    e.set_settings(Settings(force_limits=False))
    assert not e.force_limits and e.constraint_options().forces is None and not e._ctl().options.force_limits
