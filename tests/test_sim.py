"""MuJoCo replay (larkit.sim): the export loads and stands, and known answers of the certificate."""

from __future__ import annotations

import json

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from larkit.cli import main  # noqa: E402
from larkit.locomotion.rolling import roll_until_supported  # noqa: E402
from larkit.robots import get_robot  # noqa: E402
from larkit.sim import SimulateOptions, simulate, to_mjcf  # noqa: E402
from larkit.sim.metrics import compress_supports, slip_per_frame, stable_supports  # noqa: E402
from larkit.sim.mjcf import write_mjcf  # noqa: E402
from larkit.sim.replay import build, hold_still  # noqa: E402
from larkit.terrain import Slope, Step  # noqa: E402
from larkit.trajectory import Trajectory, load_trajectory, save_trajectory  # noqa: E402

TETRA_BASE = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, np.sqrt(3) / 2, 0.0]])
TETRA_EDGES = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])


def plan(frames: np.ndarray, edges: np.ndarray, dt: float, terrain: str | None = None) -> Trajectory:
    """A trajectory of the given frames, lengths from the positions, contacts from the heights."""
    frames = np.asarray(frames, dtype=float)
    lengths = np.linalg.norm(frames[:, edges[:, 0]] - frames[:, edges[:, 1]], axis=2)
    return Trajectory(
        positions=frames,
        edges=edges,
        time=dt * np.arange(len(frames)),
        min_length=0.3,
        max_length=3.0,
        diameter=0.1,
        lengths=lengths,
        contacts=frames[:, :, 2] <= 1e-9,
        masses=np.ones(frames.shape[1]),
        terrain=terrain,
    ).validate()


def apex_plan(y_end: float, duration: float = 4.0, n: int = 41) -> Trajectory:
    """The tetrahedron's apex carried from above the base's centre to y = y_end (smoothstep in time)."""
    start = np.array([0.5, np.sqrt(3) / 6, np.sqrt(2 / 3)])
    end = np.array([0.5, y_end, 0.6])
    s = np.linspace(0.0, 1.0, n)
    s = 3 * s**2 - 2 * s**3
    frames = np.array([np.vstack([TETRA_BASE, start + si * (end - start)]) for si in s])
    return plan(frames, TETRA_EDGES, duration / (n - 1))


def com(positions: np.ndarray) -> np.ndarray:
    return positions.mean(axis=-2)


def test_exported_model_loads_from_path_and_stands_still(tmp_path):
    """Acceptance: MjModel.from_xml_path, keyframe 'start', pyramid34 held 10 s: CoM drift < 1 mm."""
    robot = get_robot("pyramid34")
    traj = plan(robot.positions[None], robot.edges, 0.1)
    path = write_mjcf(traj, tmp_path / "robot.xml")
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    assert model.nbody == robot.n_vertices + 1 and model.ntendon == model.nu == robot.n_edges
    np.testing.assert_allclose(
        data.ctrl, np.linalg.norm(robot.positions[robot.edges[:, 0]] - robot.positions[robot.edges[:, 1]], axis=1)
    )
    for _ in range(round(10.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    drift = np.linalg.norm(com(data.xpos[1:]) - com(robot.positions))
    assert drift < 1e-3
    assert np.abs(data.qvel).max() < 1e-6  # at rest, not passing through


def test_lumped_masses_and_gravity_in_the_model():
    """Joint mass = vertex mass + half of each incident actuator's (the statics model); total weight = M g."""
    robot = get_robot("octahedron")

    class Limits:
        diameter, mass, stiffness = 0.1, 0.4, 2.0e5

    masses = np.arange(1.0, 7.0)
    model = mujoco.MjModel.from_xml_string(to_mjcf(robot.positions, robot.edges, Limits(), masses))
    degree = np.bincount(robot.edges.ravel(), minlength=6)
    np.testing.assert_allclose(model.body_mass[1:], masses + 0.5 * 0.4 * degree)
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], 2.0e5)
    np.testing.assert_allclose(model.opt.gravity, [0, 0, -9.81])


@pytest.mark.parametrize("terrain", [Slope.from_angle(np.radians(10.0)), Step(height_m=0.2, position=3.0, ramp=0.05)])
def test_terrain_model_stands(terrain):
    """A tetrahedron set on a 10 degree slope (a tilted plane) or before a step (an hfield) stays put."""
    P = np.vstack([TETRA_BASE, [0.5, np.sqrt(3) / 6, np.sqrt(2 / 3)]])
    P[:, 2] += terrain.height(P[:, :2])
    sm = build(P, TETRA_EDGES, get_robot("tetrahedron").limits, None, mu=0.8, terrain=terrain)
    hold_still(sm, 2.0)
    assert np.abs(sm.positions() - P).max() < 1e-3
    assert np.all(np.linalg.norm(sm.contact_forces()[:3], axis=1) > 0)  # the base rests on the terrain


def test_tips_onto_the_face_larkit_predicts(tmp_path):
    """The apex pushed past edge 0-1 (CoM outside the base): MuJoCo lands on larkit's predicted face."""
    P = np.vstack([TETRA_BASE, [0.5, -1.2, 0.5]])
    predicted = roll_until_supported(P, np.ones(4))
    assert predicted.contacts.tolist() != [0, 1, 2]
    r = simulate(plan(P[None], TETRA_EDGES, 0.1), tmp_path, SimulateOptions(settle_s=3.0, figure=False))
    seq = r["roll_sequence_match"]["simulated"]
    assert [s["support"] for s in seq] == [[0, 1, 2], sorted(predicted.contacts.tolist())]
    assert r["rolls_simulated"] == 1 and r["rolls_planned"] == 0
    assert r["verdict"] == "diverges" and "support sequence" in r["reason"]


def test_slow_plan_follows_and_fifty_times_faster_diverges(tmp_path):
    """Known answers: CoM carried to 5 cm inside edge 0-1 in 4 s follows; in 0.08 s it tips over."""
    traj = apex_plan(y_end=4 * 0.05 - np.sqrt(3) / 2)  # CoM y = (0.866 + y_apex) / 4 = 0.05
    assert abs(com(traj.positions[-1])[1] - 0.05) < 1e-12
    slow = simulate(traj, tmp_path / "slow", SimulateOptions(speed_factor=1.0))
    assert slow["verdict"] == "follows", slow["reason"]
    assert slow["com_error_max_m"] < 5e-3 and slow["com_error_final_m"] < 5e-3
    assert slow["rolls_simulated"] == slow["rolls_planned"] == 0 and slow["roll_sequence_match"]["match"]
    assert slow["max_slip_m"] < 1e-3 and slow["quasi_static_index"] < 0.05 and slow["followed_until_frame"] is None
    fast = simulate(traj, tmp_path / "fast", SimulateOptions(speed_factor=50.0))
    assert fast["verdict"] == "diverges" and 0 <= fast["followed_until_frame"] < traj.n_frames
    assert "CoM error" in fast["reason"] or "support sequence" in fast["reason"]
    assert fast["quasi_static_index"] > 10 * slow["quasi_static_index"]
    # the simulated trajectory is in the trajectory format and reads back
    sim = load_trajectory(tmp_path / "slow" / "simulated.npz")
    assert sim.complete and sim.n_frames == traj.n_frames + 40  # planned frames + 2 s of settling at 0.05 s
    assert set(sim.extra) >= {"plan_frame", "tendon_tension", "contact_force", "kinetic_energy"}
    np.testing.assert_allclose(sim.positions[: traj.n_frames], traj.positions, atol=2e-3)
    saved = json.loads((tmp_path / "slow" / "physics.json").read_text())
    for key in (
        "com_error_max_m", "com_error_final_m", "rolls_planned", "rolls_simulated", "roll_sequence_match",
        "max_slip_m", "quasi_static_index", "max_tendon_force_N", "min_clearance_m", "verdict", "sim_time_s",
        "wall_time_s",
    ):  # fmt: skip
        assert key in saved
    assert (tmp_path / "slow" / "physics.png").stat().st_size > 0


def test_tendon_forces_balance_gravity_while_held(tmp_path):
    """Held still, the contact forces carry the weight and every joint is in equilibrium."""
    traj = apex_plan(y_end=0.0, n=2)
    r = simulate(traj, None, SimulateOptions(settle_s=1.0, figure=False))
    assert r["verdict"] == "follows"
    sm = build(traj.positions[-1], TETRA_EDGES, traj.limits(), None)
    hold_still(sm, 1.0)
    P, t, F = sm.positions(), sm.tension(), sm.contact_forces()
    u = (P[TETRA_EDGES[:, 1]] - P[TETRA_EDGES[:, 0]]) / np.linalg.norm(
        P[TETRA_EDGES[:, 1]] - P[TETRA_EDGES[:, 0]], axis=1
    )[:, None]
    net = F.copy()
    net[:, 2] -= 9.81
    np.add.at(net, TETRA_EDGES[:, 0], t[:, None] * u)
    np.add.at(net, TETRA_EDGES[:, 1], -t[:, None] * u)
    assert np.abs(net).max() < 1e-6 * 4 * 9.81


def test_interrupt_keeps_the_frames_simulated(tmp_path):
    traj = apex_plan(y_end=0.0)
    seen = []

    def stop_after_ten(frame):
        seen.append(frame.plan_frame)
        if len(seen) == 10:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        simulate(traj, tmp_path, SimulateOptions(), progress=stop_after_ten)
    sim = load_trajectory(tmp_path / "simulated.npz")
    assert sim.n_frames == 10 and not sim.complete
    physics = json.loads((tmp_path / "physics.json").read_text())
    assert physics["complete"] is False and physics["verdict"] == "incomplete" and physics["frames_simulated"] == 10


def test_support_metrics_on_hand_made_cases():
    a, b, edge = frozenset({0, 1, 2}), frozenset({1, 2, 3}), frozenset({1, 2})
    times = np.arange(8) * 0.1
    sets = [a, a, edge, b, a, b, b, b]  # an edge mid-roll, a one-frame bounce back
    P = np.zeros((8, 4, 3))
    P[:, :, :2] = [[0, 0], [1, 0], [0, 1], [1, 1]]
    stable = stable_supports(sets, P, 1e-3)
    assert stable[2] == a  # tipping over the edge keeps the face it leaves
    assert compress_supports(stable, times, 0.15) == [(0, a), (5, b)]  # b, a, b: the b held from frame 5
    assert compress_supports(stable, times, 0.0) == [(0, a), (3, b), (4, a), (5, b)]
    contact = np.array([[1, 0], [1, 0], [1, 1], [0, 1], [1, 1]], dtype=bool)
    Q = np.zeros((5, 2, 3))
    Q[:, 0, 0] = [0.0, 0.1, 0.3, 0.5, 0.9]  # vertex 0 slides 0.3 m, leaves, lands at 0.9
    Q[:, 1, 1] = [0.0, 0.0, 0.2, 0.25, 0.25]
    slip = slip_per_frame(Q, contact)
    np.testing.assert_allclose(slip[:, 0], [0.0, 0.1, 0.3, 0.0, 0.0])
    np.testing.assert_allclose(slip[:, 1], [0.0, 0.0, 0.0, 0.05, 0.05])


def test_cli_simulate_and_bad_input(tmp_path, capsys):
    traj = apex_plan(y_end=0.0, n=11)
    good = save_trajectory(traj, tmp_path / "t.npz")
    assert main(["simulate", str(good), "--out", str(tmp_path / "s"), "--settle", "0.5", "--no-figure"]) == 0
    assert "follows" in capsys.readouterr().out
    no_lengths = Trajectory(**{**traj.__dict__, "lengths": None, "extra": {}})
    bad = save_trajectory(no_lengths, tmp_path / "nolengths.npz")
    for argv, needle in (
        ([str(bad)], "'lengths' missing"),
        ([str(good), "--mu", "-0.1"], "--mu"),
        ([str(good), "--speed-factor", "0"], "--speed-factor"),
        ([str(good), "--speed-factor", "-2"], "--speed-factor"),
        ([str(tmp_path / "missing.npz")], "no such file"),
        ([str(good), "--stiffness", "1e9"], "unstable"),  # too stiff for the time step: one line, not a crash
    ):
        assert main(["simulate", *argv, "--out", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err


def test_cli_export_xml_and_locomote_simulate(tmp_path, capsys):
    run = tmp_path / "run"
    rc = main(["locomote", "tetrahedron", "--max-steps", "30", "--out", str(run), "--quiet", "--simulate"])
    assert rc == 1  # 30 steps do not reach the last waypoint
    physics = json.loads((run / "simulate" / "physics.json").read_text())
    planned = load_trajectory(run / "trajectory.npz").n_frames  # 31, and one more per roll (its own frame)
    assert physics["verdict"] in ("follows", "diverges") and physics["frames_simulated"] == planned >= 31
    assert main(["export", str(run / "trajectory.npz"), "--to", str(tmp_path / "robot.xml")]) == 0
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "robot.xml"))
    assert model.nu == 6


@pytest.mark.slow
def test_sigterm_keeps_every_frame_simulated(tmp_path):
    """SIGTERM during a replay: exit 130, simulated.npz readable and incomplete, physics.json says so."""
    import os
    import signal
    import subprocess
    import sys
    import time

    long = apex_plan(y_end=0.0, duration=400.0, n=4001)  # 400 s of plan: the signal lands in the loop
    path = save_trajectory(long, tmp_path / "long.npz")
    out = tmp_path / "sim"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, "-m", "larkit", "simulate", str(path), "--out", str(out)], env=env)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (out / "simulated.npz").exists():  # the first flush: in the loop
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 130
    sim = load_trajectory(out / "simulated.npz")
    physics = json.loads((out / "physics.json").read_text())
    assert not sim.complete and 1 <= sim.n_frames < long.n_frames
    assert physics["complete"] is False and physics["verdict"] == "incomplete"
    assert physics["frames_simulated"] >= sim.n_frames
