"""Cross-validation of MuJoCo with statics: hold a configuration still, read the settled forces.

:func:`held_forces` builds the model of :mod:`larkit.sim.mjcf`, holds the start lengths,
steps until the robot is at rest and returns the axial forces (tension positive) and
the ground reactions. :func:`elastic_forces` is the independent answer: the linear
elastic truss of the same stiffness on supports that neither sink nor slide (the
contacts are pinned: MuJoCo's contacts are ~10-100 times stiffer than the truss at the
default parameters and its no-slip pass keeps them from sliding), loaded by gravity from
the unstressed start. ``larkit.statics.solve_statics`` (the statics model) is compared
too when it is installed: ``tests/test_sim_statics.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

from ..errors import InputError
from .mjcf import SimParams, actuator_stiffness, joint_masses
from .replay import build, hold_still

__all__ = ["HeldForces", "elastic_forces", "held_forces", "mujoco_contact_stiffness"]


@dataclass(frozen=True)
class HeldForces:
    """Forces of a configuration held still.

    Attributes
    ----------
    axial_force : ndarray (m,), N, tension positive
    contact_force : ndarray (n, 3), N, the ground's force on each joint
    contacts : ndarray (k,) int, the joints touching the ground
    kinetic_energy : float, J, when read (MuJoCo only; 0 for the elastic solve)
    """

    axial_force: np.ndarray
    contact_force: np.ndarray
    contacts: np.ndarray
    kinetic_energy: float = 0.0


def held_forces(
    positions: np.ndarray,
    edges: np.ndarray,
    limits: Any,
    masses: np.ndarray | None = None,
    *,
    mu: float = 0.5,
    params: SimParams | None = None,
    settle_s: float = 2.0,
    ramp_s: float = 1.0,
) -> HeldForces:
    """Hold ``positions`` in MuJoCo and read the settled forces (a robot on the plane z = 0).

    Gravity is raised from 0 to ``g`` over ``ramp_s`` seconds (so the contacts take the
    load as they would from a robot set down slowly, instead of from a drop of the order
    of the elastic sag itself), then held for ``settle_s`` seconds.
    """
    import mujoco

    sm = build(positions, edges, limits, masses, mu=mu, params=params)
    g = np.array(sm.model.opt.gravity)
    n_ramp = round(ramp_s / sm.model.opt.timestep)
    for i in range(n_ramp):
        sm.model.opt.gravity[:] = g * (i + 1) / n_ramp
        mujoco.mj_step(sm.model, sm.data)
    sm.model.opt.gravity[:] = g
    hold_still(sm, settle_s)
    cf = sm.contact_forces()
    return HeldForces(
        sm.tension(), cf, np.flatnonzero(np.linalg.norm(cf, axis=1) > 0).astype(np.int64), sm.kinetic_energy()
    )


def elastic_forces(
    positions: np.ndarray,
    edges: np.ndarray,
    limits: Any,
    masses: np.ndarray | None,
    contacts: np.ndarray,
    *,
    params: SimParams | None = None,
    slide: bool = False,
    contact_stiffness: np.ndarray | float | None = None,
) -> HeldForces:
    """The linear elastic truss on its supports under gravity (the independent method).

    ``K u = f`` with ``K = R^T diag(k) R`` (``R`` the rigidity matrix of unit directions,
    eq. 4's rows normalised), ``f`` the lumped joint weights; tension ``t = k R u``; the
    reaction on a support balances its weight and the member forces on it. A support is
    held horizontally (no slip; ``slide=True``: frictionless, only the plane's rigid
    motions held) and vertically either rigidly (``contact_stiffness=None``) or by a
    spring of that stiffness (N/m, one per contact or one for all).
    """
    params = (params or SimParams()).check()
    P = np.asarray(positions, dtype=np.float64)
    E = np.asarray(edges, dtype=np.int64)
    n = P.shape[0]
    mj = joint_masses(np.ones(n) if masses is None else np.asarray(masses, dtype=np.float64), E, limits)
    k = actuator_stiffness(limits, params)
    d = P[E[:, 1]] - P[E[:, 0]]
    L = np.linalg.norm(d, axis=1)
    u = d / L[:, None]
    R = np.zeros((E.shape[0], 3 * n))
    for j, (a, b) in enumerate(E):
        R[j, 3 * a : 3 * a + 3] = -u[j]
        R[j, 3 * b : 3 * b + 3] = u[j]
    contacts = np.asarray(contacts, dtype=np.int64)
    fixed = np.zeros(3 * n, dtype=bool)
    for c in contacts:
        fixed[3 * c + (2 if slide else 0) : 3 * c + (2 if contact_stiffness is not None else 3)] = True
    if slide:  # frictionless supports: only the plane's rigid motions (x, y, turn about z) are held
        a, b = contacts[0], contacts[1]
        fixed[[3 * a, 3 * a + 1, 3 * b + int(abs(P[b, 0] - P[a, 0]) >= abs(P[b, 1] - P[a, 1]))]] = True
    free = ~fixed
    f = np.zeros(3 * n)
    f[2::3] = -mj * params.gravity
    K = k * R.T @ R
    if contact_stiffness is not None:
        K[3 * contacts + 2, 3 * contacts + 2] += np.broadcast_to(np.asarray(contact_stiffness, float), contacts.shape)
    try:
        uf = sla.solve(K[np.ix_(free, free)], f[free], assume_a="pos")
    except (sla.LinAlgError, ValueError):
        raise InputError("elastic solve: the truss on these supports is not rigid") from None
    disp = np.zeros(3 * n)
    disp[free] = uf
    tension = k * (R @ disp)
    # reaction = -(weight + member forces) at each support; member j pulls a toward b with t_j
    member = np.zeros((n, 3))
    np.add.at(member, E[:, 0], tension[:, None] * u)
    np.add.at(member, E[:, 1], -tension[:, None] * u)
    reaction = np.zeros((n, 3))
    reaction[contacts] = -(f.reshape(n, 3)[contacts] + member[contacts])
    return HeldForces(tension, reaction, contacts)


def mujoco_contact_stiffness(joint_mass: np.ndarray, params: SimParams | None = None) -> np.ndarray:
    """Vertical stiffness (N/m) of MuJoCo's soft contact under a joint of mass ``joint_mass`` (kg), at rest.

    MuJoCo's soft constraint at rest gives ``R f = -k r`` with ``k = 1 / (d^2 tc^2 zeta^2)``
    the ``solref`` stiffness and ``R = (1 - d) / d * A`` its regulariser, ``A = 1 / m``
    for a point mass on slides: a spring ``f / r`` proportional to the mass. The value
    read from held robots is ``m / (tc^2 zeta^2 (1 - d))`` (6.25e6 N/m per kg at the
    defaults, equal to 7 digits on every contact of pyramid34 with random masses), the
    formula above to within the d^2 of MuJoCo's reference acceleration scaling.
    """
    p = (params or SimParams()).check()
    d = p.contact_impedance
    return np.asarray(joint_mass, dtype=np.float64) / (p.contact_timeconst**2 * p.contact_dampratio**2 * (1.0 - d))
