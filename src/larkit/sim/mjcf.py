"""MJCF export: a larkit robot (or trajectory frame) as a MuJoCo model.

The model (``docs/dynamics.md``):

* every joint (vertex) is a body on three slide joints (x, y, z: a point mass, no
  rotation) carrying its mass plus half the mass of every actuator that meets it, as in
  the statics model, with a sphere geom of radius ``diameter / 2`` that touches only the
  ground, with friction ``mu``;
* every actuator is a spatial tendon between the two joints' sites, driven by a
  position actuator ``f = kp (L_target - L) - kv L_dot`` along it (``f > 0`` pushes, so
  the member's tension is ``-f``): ``kp`` is the actuator's axial stiffness (N/m) and
  ``kv`` its damping (N s/m);
* the ground is the plane ``z = 0`` lowered by the sphere radius (so a vertex at
  ``z = 0`` in larkit rests on it), a tilted plane for a slope, or an ``hfield`` sampled
  from any other terrain; gravity is ``-g e_z``.

The defaults of :class:`SimParams` were chosen by measurement
(``benchmarks/bench_sim.py``, ``docs/dynamics.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import InputError
from ..terrain import FlatGround, Slope, Terrain

__all__ = ["SimParams", "actuator_stiffness", "joint_masses", "to_mjcf", "write_mjcf"]

#: Actuator mass (kg) used when the robot's limits give none: the statics model's
#: ``ActuatorLimits.mass`` once present, else none (the vertex masses carry everything).
_DEFAULT_ACTUATOR_MASS = 0.0


@dataclass(frozen=True)
class SimParams:
    """Numerical parameters of the MuJoCo model (SI units).

    Attributes
    ----------
    stiffness : float
        Axial stiffness of an actuator (N/m), used when the robot's limits give none
        (``ActuatorLimits.stiffness``). 1e6 N/m: a 50 N member force shortens a member
        by 0.05 mm. Over the S's first 66 frames, where the formation plan nears a
        singular configuration (sigma_min(R) 0.35 -> 0.09), pyramid34 bends out of its
        planned shape by 133 mm at 1e5 N/m, 48 mm at 3e5, 8.5 mm at 1e6 and 1.4 mm at 1e7;
        1e7 needs a 0.1 ms step (unstable at 0.5 ms) and costs 6 times the wall time
        (``benchmarks/bench_sim_stiffness.py``).
    damping_ratio : float
        Actuator damping as a fraction of the critical damping ``2 sqrt(kp m)`` of one
        member between two joints of the median mass. Damping acts only on length
        changes, never on rigid motion; 0.1, 0.5 and 1 give shape errors of 9.5, 8.5 and
        8.4 mm on the same test (``benchmarks/bench_sim_stiffness.py``): 0.5.
    timestep : float
        MuJoCo's time step (s): 0.5 ms, at which 1e6 N/m is stable and 1e7 N/m is not.
    contact_timeconst : float
        ``solref`` time constant of the ground contacts (s): 4 ms, at least twice the
        time step as MuJoCo advises. At rest a contact is a vertical spring of
        ``m / (tc^2 (1 - d))`` = 6.25e6 N/m per kg of the joint (measured,
        ``larkit.sim.statics_check.mujoco_contact_stiffness``): pyramid34's supports sink
        3-4 micrometres.
    contact_dampratio : float
        ``solref`` damping ratio of the contacts (1: critically damped, no bounce).
    contact_impedance : float
        ``solimp`` impedance of the contacts (dmin = dmax): 0.99.
    joint_damping : float
        Viscous damping of every joint against the world (N s/m): 0 (it would be air
        drag); a held robot may use it to come to rest sooner, which changes no force at rest.
    cone, impratio : str, float
        MuJoCo's friction cone and impedance ratio: the elliptic cone, whose held forces
        agree with the elastic solve (the pyramidal one left a 4.5 % difference on pyramid34).
    noslip_iterations : int
        MuJoCo's post-solver that removes the creep of soft friction, so a contact that
        should stick does (a held robot drifts < 1 mm in 10 s; measured in the tests).
    gravity : float
        m/s^2.
    """

    stiffness: float = 1.0e6
    damping_ratio: float = 0.5
    timestep: float = 5.0e-4
    contact_timeconst: float = 4.0e-3
    contact_dampratio: float = 1.0
    noslip_iterations: int = 4
    contact_impedance: float = 0.99
    joint_damping: float = 0.0
    cone: str = "elliptic"
    impratio: float = 1.0
    gravity: float = 9.81

    def check(self) -> SimParams:
        for name in ("stiffness", "timestep", "contact_timeconst", "contact_dampratio", "gravity"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"sim parameter {name}: must be a positive finite number, got {v!r}")
        if not (math.isfinite(self.damping_ratio) and self.damping_ratio >= 0):
            raise InputError(f"sim parameter damping_ratio: must be >= 0, got {self.damping_ratio!r}")
        if self.noslip_iterations < 0:
            raise InputError(f"sim parameter noslip_iterations: must be >= 0, got {self.noslip_iterations}")
        return self

    def with_(self, **changes: Any) -> SimParams:
        return replace(self, **changes).check()


def _limit_attr(limits: Any, name: str, default: Any) -> Any:
    value = getattr(limits, name, None)
    return default if value is None else value


def joint_masses(masses: np.ndarray, edges: np.ndarray, limits: Any) -> np.ndarray:
    """Lumped joint masses (n,), kg: the vertex mass plus half of each incident actuator's mass.

    ``limits.mass`` (kg per actuator) when the limits have it, else
    ``_DEFAULT_ACTUATOR_MASS``.
    """
    mass = float(_limit_attr(limits, "mass", _DEFAULT_ACTUATOR_MASS))
    degree = np.bincount(edges.reshape(-1), minlength=len(masses))
    return np.asarray(masses, dtype=np.float64) + 0.5 * mass * degree


def actuator_stiffness(limits: Any, params: SimParams) -> float:
    """Axial stiffness (N/m) of every actuator: ``limits.stiffness`` or ``params.stiffness``."""
    return float(_limit_attr(limits, "stiffness", params.stiffness))


def _num(v: float) -> str:
    return f"{float(v):.12g}"


def _vec(v: Any) -> str:
    return " ".join(_num(x) for x in np.asarray(v, dtype=np.float64).reshape(-1))


def _ground_xml(terrain: Terrain | None, radius: float, positions: np.ndarray, extent: float) -> tuple[str, str]:
    """(asset XML, worldbody geom XML) of the ground, lowered by ``radius`` along its normal."""
    common = 'name="ground" contype="0" conaffinity="1" condim="3" friction="{mu} 0.005 0.0001"'
    if terrain is None or isinstance(terrain, FlatGround):
        z0 = 0.0 if terrain is None else float(terrain.z0)
        return "", f'<geom {common} type="plane" size="0 0 1" pos="0 0 {_num(z0 - radius)}"/>'
    if isinstance(terrain, Slope):
        g = np.asarray(terrain.gradient_xy, dtype=np.float64)
        normal = np.array([-g[0], -g[1], 1.0]) / math.sqrt(1.0 + g @ g)
        point = np.array([0.0, 0.0, float(terrain.z0)]) - radius * normal
        # quaternion turning e_z onto the normal
        axis = np.cross([0.0, 0.0, 1.0], normal)
        s = float(np.linalg.norm(axis))
        angle = math.atan2(s, float(normal[2]))
        q = [1.0, 0.0, 0.0, 0.0] if s < 1e-15 else [math.cos(angle / 2), *(math.sin(angle / 2) * axis / s)]
        return "", f'<geom {common} type="plane" size="0 0 1" pos="{_vec(point)}" quat="{_vec(q)}"/>'
    # any other terrain: an hfield sampled on a grid around the robot's path
    lo = positions[:, :2].min(axis=0) - extent
    hi = positions[:, :2].max(axis=0) + extent
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    res = 0.02  # m between samples: finer than a 0.05 m step ramp
    ncol = int(min(1000, max(2, math.ceil(2 * half[0] / res) + 1)))
    nrow = int(min(1000, max(2, math.ceil(2 * half[1] / res) + 1)))
    xs = np.linspace(lo[0], hi[0], ncol)
    ys = np.linspace(lo[1], hi[1], nrow)
    X, Y = np.meshgrid(xs, ys)  # row r is y = ys[r]
    h = terrain.height(np.column_stack([X.ravel(), Y.ravel()])).reshape(nrow, ncol)
    hmin, hmax = float(h.min()), float(h.max())
    span = max(hmax - hmin, 1e-6)
    elev = (h - hmin) / span
    asset = (
        f'<hfield name="terrain" nrow="{nrow}" ncol="{ncol}" size="{_vec([half[0], half[1], span, 1.0])}" '
        f'elevation="{_vec(elev)}"/>'
    )
    geom = f'<geom {common} type="hfield" hfield="terrain" pos="{_vec([centre[0], centre[1], hmin - radius])}"/>'
    return asset, geom


def to_mjcf(
    positions: Any,
    edges: Any,
    limits: Any,
    masses: Any = None,
    *,
    mu: float = 0.5,
    terrain: Terrain | None = None,
    params: SimParams | None = None,
    path_extent: np.ndarray | None = None,
    name: str = "larkit",
) -> str:
    """The MJCF XML of a robot in the configuration ``positions``.

    Parameters
    ----------
    positions : array (n, 3), metres
        The configuration: bodies start here, tendon targets are not set (the caller
        sets ``ctrl``; :func:`larkit.sim.replay.build` holds the start lengths).
    edges : array (m, 2) int
    limits : ActuatorLimits
        ``diameter`` sets the sphere radius; ``mass`` and ``stiffness`` when present.
    masses : array (n,) or None, kg
        Vertex masses (default 1 kg each, as :class:`larkit.model.Robot`).
    mu : float
        Coulomb friction coefficient of the ground contacts (>= 0).
    terrain : Terrain or None
        None is the plane ``z = 0``.
    params : SimParams
    path_extent : array (k, 3) or None
        Points the robot may reach (for example every frame of a trajectory): the
        height field of a general terrain covers them, with a 2 m margin.

    Returns
    -------
    str
        The model; ``mujoco.MjModel.from_xml_string`` loads it.
    """
    params = (params or SimParams()).check()
    P = np.asarray(positions, dtype=np.float64)
    E = np.asarray(edges, dtype=np.int64)
    n = P.shape[0]
    if not (isinstance(mu, (int, float)) and math.isfinite(mu) and mu >= 0):
        raise InputError(f"mu: the friction coefficient must be a finite number >= 0, got {mu!r}")
    mass_v = np.ones(n) if masses is None else np.asarray(masses, dtype=np.float64)
    mj = joint_masses(mass_v, E, limits)
    kp = actuator_stiffness(limits, params)
    if not (math.isfinite(kp) and kp > 0):
        raise InputError(f"limits.stiffness: must be a positive number of N/m, got {kp!r}")
    # critical damping of one member between two joints of the median mass (reduced mass m/2)
    kv = params.damping_ratio * 2.0 * math.sqrt(kp * float(np.median(mj)) / 2.0)
    radius = 0.5 * float(limits.diameter)
    inertia = 0.4 * mj * radius**2  # a solid sphere's; unused by slide joints, but must be positive
    extent = P if path_extent is None else np.asarray(path_extent, dtype=np.float64).reshape(-1, 3)
    asset, ground = _ground_xml(terrain, radius, extent, 2.0)
    ground = ground.replace("{mu}", _num(mu))
    lines = [
        f"<mujoco model={quoteattr(name)}>",
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{_num(params.timestep)}" gravity="0 0 {_num(-params.gravity)}" '
        f'integrator="implicitfast" noslip_iterations="{params.noslip_iterations}" '
        f'cone="{params.cone}" impratio="{_num(params.impratio)}"/>',
        f'  <default><geom solref="{_num(params.contact_timeconst)} {_num(params.contact_dampratio)}" '
        f'solimp="{_num(params.contact_impedance)} {_num(params.contact_impedance)} 0.001"/></default>',
        f"  <asset>{asset}</asset>" if asset else "",
        "  <worldbody>",
        f"    {ground}",
    ]
    jd = f'damping="{_num(params.joint_damping)}"'
    for i in range(n):
        lines.append(
            f'    <body name="v{i}" pos="{_vec(P[i])}"><inertial pos="0 0 0" mass="{_num(mj[i])}" '
            f'diaginertia="{_vec([inertia[i]] * 3)}"/>'
            f'<joint name="v{i}x" type="slide" axis="1 0 0" {jd}/><joint name="v{i}y" type="slide" axis="0 1 0" {jd}/>'
            f'<joint name="v{i}z" type="slide" axis="0 0 1" {jd}/>'
            f'<geom name="g{i}" type="sphere" size="{_num(radius)}" mass="0" contype="1" conaffinity="0" '
            f'condim="3" friction="{_num(mu)} 0.005 0.0001"/><site name="s{i}"/></body>'
        )
    lines.append("  </worldbody>")
    lines.append("  <tendon>")
    for j, (a, b) in enumerate(E):
        lines.append(
            f'    <spatial name="t{j}" width="{_num(radius / 2)}"><site site="s{a}"/><site site="s{b}"/></spatial>'
        )
    lines.append("  </tendon>")
    lines.append("  <actuator>")
    for j in range(len(E)):
        lines.append(f'    <position name="a{j}" tendon="t{j}" kp="{_num(kp)}" kv="{_num(kv)}"/>')
    lines.append("  </actuator>")
    # the start: joints at rest, actuators holding the start lengths (mj_resetDataKeyframe(m, d, 0))
    L0 = np.linalg.norm(P[E[:, 0]] - P[E[:, 1]], axis=1)
    lines.append(f'  <keyframe><key name="start" qpos="{_vec(np.zeros(3 * n))}" ctrl="{_vec(L0)}"/></keyframe>')
    lines.append("</mujoco>")
    return "\n".join(line for line in lines if line) + "\n"


def write_mjcf(traj: Any, path: Any, *, mu: float = 0.5, frame: int = 0, params: SimParams | None = None) -> Any:
    """Write the MJCF of a trajectory's robot at ``frame`` (its terrain, masses, limits) to ``path``.

    The file's keyframe ``start`` holds the frame's lengths: after
    ``mujoco.mj_resetDataKeyframe(model, data, 0)`` the robot stands still.

    Returns
    -------
    pathlib.Path
    """
    from pathlib import Path

    from ..runio import write_text_atomic

    if not -traj.n_frames <= frame < traj.n_frames:
        raise InputError(f"frame {frame}: the trajectory has {traj.n_frames} frames")
    xml = to_mjcf(
        traj.positions[frame],
        traj.edges,
        traj.limits(),
        traj.masses,
        mu=mu,
        terrain=traj.terrain_model(),
        params=params,
        path_extent=traj.positions.reshape(-1, 3),
        name=traj.robot_name or "larkit",
    )
    out = Path(path)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out}: cannot create the folder ({exc.strerror})") from None
    write_text_atomic(out, xml)
    return out
