r"""Can the load be carried at all? A convex feasibility problem over the self-stresses.

The elastic solution is one way of carrying the weight; a statically indeterminate robot
(pyramid34 has 12 self-stresses, more with its contacts) has a family of them, reached
by prestressing the actuators. Over the axial forces ``t`` and the reactions ``r`` this is

.. math::

    \min_{t, r, \rho} \rho \quad \text{s.t.} \quad R^T t - S_c r = w, \quad
    -\rho\, c_{max} \le t \le \rho\, t_{max}, \quad \|r_{t,j}\| \le \mu\, r_{n,j}

(the exact friction cone, a second-order cone per contact), solved by Clarabel. The load
can be carried within the limits when it is feasible with ``rho <= 1``. Without force
limits it only asks whether some equilibrium respects the friction cones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, SolverError
from ..kinematics import rigidity_matrix
from ..model import Robot
from .equilibrium import _check_contacts, joint_loads

__all__ = ["CarryResult", "carriable"]


@dataclass(frozen=True)
class CarryResult:
    """The answer of :func:`carriable`.

    Attributes
    ----------
    feasible : bool
        Some equilibrium satisfies the friction cones and (``load_ratio <= 1``) the limits.
    load_ratio : float
        The smallest achievable largest force-over-limit ratio (NaN without force limits;
        inf when no equilibrium fits in the friction cones).
    axial_force : ndarray (m,) or None
        A carrying self-stress (N, tension positive), when one exists.
    contact_force : ndarray (n, 3) or None
        Its reactions (N).
    status : str
        Clarabel's status.
    """

    feasible: bool
    load_ratio: float
    axial_force: np.ndarray | None
    contact_force: np.ndarray | None
    status: str


def _tangents(nrm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.where(np.abs(nrm[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(nrm, a)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(nrm, t1)


def carriable(
    robot: Robot,
    positions: np.ndarray,
    contacts: np.ndarray,
    *,
    mu: float = 0.5,
    gravity: float = 9.81,
    normals: np.ndarray | None = None,
) -> CarryResult:
    """Whether some self-stress carries the weight within the force limits and friction cones.

    Parameters
    ----------
    robot : Robot
    positions : ndarray, shape (n, 3)
        The configuration (m).
    contacts : array of int, shape (c,)
        The vertices on the ground (they may push, never pull, and not slide).
    mu : float
        Friction coefficient.
    gravity : float
        m/s^2 along -z.
    normals : ndarray, shape (c, 3), optional
        Ground normals at the contacts; +z by default.

    Returns
    -------
    CarryResult

    Raises
    ------
    InputError
        Bad ``mu``, ``gravity``, positions, contacts or normals (a shape, NaN, a zero normal).
    SolverError
        Clarabel failed in a way that is not a plain (in)feasibility.
    """
    import clarabel

    if not (math.isfinite(mu) and mu > 0):
        raise InputError(f"mu: must be a positive number, got {mu!r}")
    if not (math.isfinite(gravity) and gravity >= 0):
        raise InputError(f"gravity: must be a finite number >= 0 m/s^2, got {gravity!r}")
    n, m = robot.n_vertices, robot.n_edges
    pos = np.asarray(positions, dtype=np.float64)
    if pos.shape != (n, 3) or not np.all(np.isfinite(pos)):
        raise InputError(f"positions: expected a finite ({n}, 3) array, got shape {pos.shape}")
    c = _check_contacts(contacts, n)
    nc = len(c)
    nrm = np.tile([0.0, 0.0, 1.0], (nc, 1)) if normals is None else np.asarray(normals, dtype=np.float64)
    if nrm.shape != (nc, 3) or not np.all(np.isfinite(nrm)) or not np.all(np.linalg.norm(nrm, axis=1) > 0):
        raise InputError(f"normals: expected a finite ({nc}, 3) array of nonzero vectors, got shape {nrm.shape}")
    nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    t1, t2 = _tangents(nrm)
    lim = robot.limits
    limited = lim.max_tension is not None or lim.max_compression is not None
    nv = m + 3 * nc + (1 if limited else 0)
    R = rigidity_matrix(pos, robot.edges)
    Sc = sp.csr_matrix((np.ones(3 * nc), ((3 * c[:, None] + np.arange(3)).ravel(), np.arange(3 * nc))), (3 * n, 3 * nc))
    blocks = [R.T, -Sc] + ([sp.csr_matrix((3 * n, 1))] if limited else [])
    A_rows = [sp.hstack(blocks, format="csc")]
    b_rows = [joint_loads(robot, gravity).reshape(-1)]
    cones: list = [clarabel.ZeroConeT(3 * n)]
    if limited:
        I_m = sp.identity(m, format="csc")
        Z = sp.csc_matrix((m, 3 * nc))
        ineq = []
        if lim.max_tension is not None:
            ineq.append(sp.hstack([I_m, Z, sp.csc_matrix(-lim.max_tension * np.ones((m, 1)))]))
        if lim.max_compression is not None:
            ineq.append(sp.hstack([-I_m, Z, sp.csc_matrix(-lim.max_compression * np.ones((m, 1)))]))
        G = sp.vstack(ineq, format="csc")
        A_rows.append(G)
        b_rows.append(np.zeros(G.shape[0]))
        cones.append(clarabel.NonnegativeConeT(G.shape[0]))
    for j in range(nc):  # s = (mu r.n, r.t1, r.t2) in the second-order cone
        row = sp.lil_matrix((3, nv))
        for a, vec in enumerate((mu * nrm[j], t1[j], t2[j])):
            row[a, m + 3 * j : m + 3 * j + 3] = -vec
        A_rows.append(row.tocsc())
        b_rows.append(np.zeros(3))
        cones.append(clarabel.SecondOrderConeT(3))
    A = sp.vstack(A_rows, format="csc")
    b = np.concatenate(b_rows)
    q = np.zeros(nv)
    if limited:
        q[-1] = 1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    try:
        sol = clarabel.DefaultSolver(sp.csc_matrix((nv, nv)), q, A, b, cones, settings).solve()
    except Exception as exc:  # Clarabel raises plain exceptions on bad data
        raise SolverError(f"clarabel failed on the carrying problem: {exc}") from None
    status = str(sol.status)
    if "Infeasible" in status:
        return CarryResult(False, math.inf if limited else math.nan, None, None, status)
    if not status.endswith("Solved"):  # AlmostSolved counts: its tolerances are still 1e-4
        raise SolverError(f"clarabel: {status} on the carrying problem")
    x = np.asarray(sol.x)
    ratio = float(x[-1]) if limited else math.nan
    cf = np.zeros((n, 3))
    cf[c] = x[m : m + 3 * nc].reshape(nc, 3)
    return CarryResult(bool(not limited or ratio <= 1.0), ratio, x[:m], cf, status)
