"""Replay a trajectory's actuator lengths L(t) in MuJoCo and record what the robot does.

:func:`replay` plays the recorded lengths as position targets of the tendon actuators,
interpolated linearly at every MuJoCo time step, with time scaled by ``speed_factor``
(F = 2 runs the plan twice as fast: plan time ``t`` is reached at simulated time
``t / F``). After the last frame the last lengths are held for ``settle_s`` seconds.
The robot is recorded at every planned frame (at its scaled time) and every
``settle_record_s`` while it settles. The caller (``larkit.sim.run``) writes the frames
as they come, so an interrupted replay keeps what it computed.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError, LarkitError
from ..kinematics import lengths as edge_lengths
from .mjcf import SimParams, joint_masses, to_mjcf

__all__ = ["SimFrame", "SimModel", "SimulationUnstableError", "build", "hold_still", "replay"]


class SimulationUnstableError(LarkitError):
    """MuJoCo's state blew up (too stiff for the time step); the message says when and what to change."""


def _check_stable(sm: SimModel, t: float) -> None:
    import mujoco

    if sm.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
        raise SimulationUnstableError(
            f"MuJoCo became unstable before t = {t:.3f} s "
            f"(stiffness {sm.model.actuator_gainprm[0, 0]:g} N/m, time step {sm.model.opt.timestep:g} s): "
            "lower --stiffness or --timestep"
        )


@dataclass
class SimModel:
    """A loaded MuJoCo model of a robot and the maps between it and larkit's arrays."""

    model: Any  # mujoco.MjModel
    data: Any  # mujoco.MjData
    xml: str
    masses: np.ndarray  # (n,) lumped joint masses, kg
    edges: np.ndarray  # (m, 2)
    ground_geom: int
    vertex_of_geom: np.ndarray  # geom id -> vertex index or -1

    @property
    def n(self) -> int:
        return int(self.masses.shape[0])

    def positions(self) -> np.ndarray:
        """Joint positions (n, 3), m."""
        return np.array(self.data.xpos[1 : self.n + 1])

    def velocities(self) -> np.ndarray:
        """Joint velocities (n, 3), m/s (three slide joints per body, in x, y, z order)."""
        return np.array(self.data.qvel).reshape(self.n, 3)

    def kinetic_energy(self) -> float:
        """J; the slide joints make the mass matrix diagonal."""
        v = np.asarray(self.data.qvel).reshape(self.n, 3)
        return 0.5 * float(np.sum(self.masses[:, None] * v * v))

    def tension(self) -> np.ndarray:
        """Axial force of every actuator (m,), N, tension positive (the actuator force pushes when > 0)."""
        return -np.array(self.data.actuator_force)

    def contact_forces(self) -> np.ndarray:
        """Ground reaction on every joint (n, 3), N, in world axes (zero where there is no contact)."""
        import mujoco

        out = np.zeros((self.n, 3))
        buf = np.zeros(6)
        d = self.data
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if self.ground_geom not in (g1, g2):
                continue
            v = int(self.vertex_of_geom[g2 if g1 == self.ground_geom else g1])
            if v < 0:
                continue
            mujoco.mj_contactForce(self.model, d, i, buf)
            # contact frame rows: normal, two tangents; the force acts on geom2 along +normal
            f = np.asarray(c.frame).reshape(3, 3).T @ buf[:3]
            out[v] += f if g2 != self.ground_geom else -f
        return out


def build(
    positions: np.ndarray,
    edges: np.ndarray,
    limits: Any,
    masses: np.ndarray | None,
    *,
    mu: float = 0.5,
    terrain: Any = None,
    params: SimParams | None = None,
    path_extent: np.ndarray | None = None,
) -> SimModel:
    """Load the MJCF of :func:`larkit.sim.mjcf.to_mjcf` with its actuators holding the start lengths."""
    import mujoco

    xml = to_mjcf(positions, edges, limits, masses, mu=mu, terrain=terrain, params=params, path_extent=path_extent)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    E = np.asarray(edges, dtype=np.int64)
    P = np.asarray(positions, dtype=np.float64)
    mass_v = np.ones(P.shape[0]) if masses is None else np.asarray(masses, dtype=np.float64)
    data.ctrl[:] = edge_lengths(P, E)
    mujoco.mj_forward(model, data)
    ground = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    vog = np.full(model.ngeom, -1, dtype=np.int64)
    for i in range(P.shape[0]):
        vog[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"g{i}")] = i
    return SimModel(model, data, xml, joint_masses(mass_v, E, limits), E, int(ground), vog)


@dataclass
class SimFrame:
    """One recorded instant of a replay.

    Attributes
    ----------
    time : float
        Simulated time (s).
    plan_time : float
        The plan's time whose lengths are commanded (s); the last frame's time while settling.
    plan_frame : int
        Index of the planned frame recorded here, or -1 for a settling frame.
    positions : ndarray (n, 3), m
    tension : ndarray (m,), N
    contact_force : ndarray (n, 3), N
    kinetic_energy : float
        J, at this instant.
    kinetic_energy_max : float
        J, the largest over every MuJoCo step since the previous frame.
    wall_time : float
        Seconds since the replay started.
    """

    time: float
    plan_time: float
    plan_frame: int
    positions: np.ndarray
    tension: np.ndarray
    contact_force: np.ndarray
    kinetic_energy: float
    kinetic_energy_max: float
    wall_time: float


def _frame(sm: SimModel, plan_time: float, plan_frame: int, ke_max: float, t0: float) -> SimFrame:
    return SimFrame(
        time=float(sm.data.time),
        plan_time=plan_time,
        plan_frame=plan_frame,
        positions=sm.positions(),
        tension=sm.tension(),
        contact_force=sm.contact_forces(),
        kinetic_energy=sm.kinetic_energy(),
        kinetic_energy_max=ke_max,
        wall_time=_time.perf_counter() - t0,
    )


def replay(
    sm: SimModel,
    plan_time: np.ndarray,
    plan_lengths: np.ndarray,
    *,
    speed_factor: float = 1.0,
    settle_s: float = 2.0,
    settle_record_s: float = 0.05,
    should_stop: Callable[[], bool] | None = None,
) -> Iterator[SimFrame]:
    """Play ``plan_lengths`` (T, m) at ``plan_time`` (T,) as actuator targets; yield frames.

    Yields the start (plan frame 0), then one frame per planned frame at simulated time
    ``(plan_time[k] - plan_time[0]) / speed_factor``, then settling frames.
    """
    import mujoco

    if not (math.isfinite(speed_factor) and speed_factor > 0):
        raise InputError(f"--speed-factor: must be a number > 0, got {speed_factor}")
    if not (math.isfinite(settle_s) and settle_s >= 0):
        raise InputError(f"--settle: must be a time >= 0 s, got {settle_s}")
    # MuJoCo's own warning text goes to stderr; instability is reported as one error instead
    mujoco.set_mju_user_warning(lambda msg: None)
    t_plan = np.asarray(plan_time, dtype=np.float64) - float(plan_time[0])
    L = np.asarray(plan_lengths, dtype=np.float64)
    m, d = sm.model, sm.data
    dt = float(m.opt.timestep)
    t0 = _time.perf_counter()
    d.ctrl[:] = L[0]
    yield _frame(sm, 0.0, 0, sm.kinetic_energy(), t0)
    step = 0
    T = len(t_plan)
    for k in range(1, T):
        ke_max = 0.0
        t_end = t_plan[k] / speed_factor
        # steps until the simulated time reaches this frame's scaled time
        while (step + 1) * dt <= t_end + 1e-12:
            tp = min((step + 1) * dt * speed_factor, t_plan[k])  # the target at the end of this step
            span = t_plan[k] - t_plan[k - 1]
            frac = 1.0 if span <= 0 else (tp - t_plan[k - 1]) / span
            d.ctrl[:] = L[k - 1] + frac * (L[k] - L[k - 1])
            mujoco.mj_step(m, d)
            step += 1
            ke_max = max(ke_max, sm.kinetic_energy())
        if t_plan[k] == t_plan[k - 1]:  # a frame at the same time (a roll record): its lengths now
            d.ctrl[:] = L[k]
        _check_stable(sm, step * dt)
        yield _frame(sm, float(t_plan[k]), k, ke_max, t0)
        if should_stop is not None and should_stop():
            return
    d.ctrl[:] = L[-1]
    n_settle = round(settle_s / settle_record_s) if settle_s > 0 else 0
    per = max(1, round(settle_record_s / dt))
    for _ in range(n_settle):
        ke_max = 0.0
        for _ in range(per):
            mujoco.mj_step(m, d)
            ke_max = max(ke_max, sm.kinetic_energy())
        _check_stable(sm, float(d.time))
        yield _frame(sm, float(t_plan[-1]), -1, ke_max, t0)


def hold_still(sm: SimModel, duration_s: float) -> None:
    """Step ``duration_s`` seconds with the actuators holding their current targets."""
    import mujoco

    for _ in range(round(duration_s / sm.model.opt.timestep)):
        mujoco.mj_step(sm.model, sm.data)
