r"""Derivative of the elastic equilibrium with respect to the positions (for the step).

With ``t = D R_f u_f``, ``R_f^T t = w_f`` and ``r_c = R_c^T t - w_c`` (see
:mod:`larkit.statics.equilibrium`), a change ``dx`` of the configuration changes ``R``:
``dR u = A dx`` with rows ``q_k = P_k (u_i - u_j)`` (``P_k = (I - d_k d_k^T) / L_k``, the
derivative of the unit direction) and ``dR^T t = K_g dx`` with the geometric stiffness
``K_g = sum_k t_k B_k^T P_k B_k``. Differentiating the equilibrium,

.. math::

    du_f = -K_{ff}^{-1} (K_{g,f} + R_f^T D A) dx, \quad dt = D A dx + D R_f du_f,
    \quad dr_c = K_{g,c} dx + R_c^T dt .

A linear functional ``g = F_t t + F_r r_c`` then has the gradient
``F D A - Z^T (K_{g,f} + R_f^T D A) + F_r K_{g,c}`` with ``F = F_t + F_r R_c^T`` and the
adjoint ``Z = K_ff^{-1} R_f^T D F^T``: one solve per row of ``F``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import NotRigidError
from ..kinematics import rigidity_matrix
from ..model import Robot
from .equilibrium import StaticsResult, _Factor, supported_split

__all__ = ["functional_gradient", "statics_jacobians"]


def _pieces(robot: Robot, positions: np.ndarray, res: StaticsResult):
    if not res.rigid:
        raise NotRigidError("statics: no derivative where the supported framework is not infinitesimally rigid")
    n, m = robot.n_vertices, robot.n_edges
    e = robot.edges
    pos = np.asarray(positions, dtype=np.float64)
    d = pos[e[:, 0]] - pos[e[:, 1]]
    L = np.linalg.norm(d, axis=1)
    unit = d / L[:, None]
    du = res.displacement[e[:, 0]] - res.displacement[e[:, 1]]
    q = (du - unit * np.einsum("ij,ij->i", unit, du)[:, None]) / L[:, None]
    cols = np.concatenate([3 * e[:, :1] + np.arange(3), 3 * e[:, 1:] + np.arange(3)], axis=1)
    A = sp.csr_matrix(
        (np.concatenate([q, -q], axis=1).ravel(), (np.repeat(np.arange(m), 6), cols.ravel())), shape=(m, 3 * n)
    )
    # K_g: per edge the 6x6 block t_k [[P, -P], [-P, P]]
    P = (np.eye(3)[None] - unit[:, :, None] * unit[:, None, :]) / L[:, None, None] * res.axial_force[:, None, None]
    blk = np.concatenate([np.concatenate([P, -P], axis=2), np.concatenate([-P, P], axis=2)], axis=1)
    rr = np.broadcast_to(cols[:, :, None], (m, 6, 6)).ravel()
    cc = np.broadcast_to(cols[:, None, :], (m, 6, 6)).ravel()
    Kg = sp.csr_matrix((blk.ravel(), (rr, cc)), shape=(3 * n, 3 * n))
    R = rigidity_matrix(pos, e).tocsc()
    free, held = supported_split(n, res.contacts)
    k = robot.limits.axial_stiffness
    Rf, Rc = R[:, free], R[:, held]
    fac = _Factor((Rf.T @ Rf).tocsc() * k)
    M = Kg[free] + k * (Rf.T @ A)
    return A, Kg, Rf, Rc, held, fac, M, k


def functional_gradient(
    robot: Robot, positions: np.ndarray, res: StaticsResult, F_t: np.ndarray, F_r: np.ndarray | None = None
) -> np.ndarray:
    """Gradient ``(p, 3n)`` of ``g = F_t t + F_r r_c`` with respect to the positions.

    Parameters
    ----------
    robot : Robot
    positions : ndarray, shape (n, 3)
        The configuration ``res`` was solved at (m).
    res : StaticsResult
        From :func:`larkit.statics.solve_statics` (rigid).
    F_t : ndarray, shape (p, m)
        Weights of the axial forces (1/N times the units of g).
    F_r : ndarray, shape (p, 3c), optional
        Weights of the contact reactions, contact-major (``res.contacts`` order, x y z).

    Returns
    -------
    ndarray, shape (p, 3n)
        ``dg/dx`` in the vertex-major ordering, units of g per metre.
    """
    A, Kg, Rf, Rc, held, fac, M, k = _pieces(robot, positions, res)
    F_t = np.atleast_2d(np.asarray(F_t, dtype=np.float64))
    F = F_t.copy()
    if F_r is not None:
        F_r = np.atleast_2d(np.asarray(F_r, dtype=np.float64))
        F = F + np.asarray((Rc @ F_r.T).T)
    Z = fac.solve(np.asarray(k * (Rf.T @ F.T)))
    grad = k * np.asarray((A.T @ F.T).T) - np.asarray((M.T @ Z).T)
    if F_r is not None:
        grad += np.asarray((Kg[held].T @ F_r.T).T)
    return grad


def statics_jacobians(robot: Robot, positions: np.ndarray, res: StaticsResult) -> tuple[np.ndarray, np.ndarray]:
    """Dense Jacobians ``dt/dx`` ``(m, 3n)`` (N/m) and ``dr_c/dx`` ``(3c, 3n)`` (N/m)."""
    m, c = robot.n_edges, len(res.contacts)
    dt = functional_gradient(robot, positions, res, np.eye(m))
    dr = functional_gradient(robot, positions, res, np.zeros((3 * c, m)), np.eye(3 * c))
    return dt, dr
