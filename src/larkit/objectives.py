r"""Pluggable costs of the DesiredMotion QP (eq. 13): eq. 14, its L1 variant, eq. 15-17, eq. 23.

Each objective turns the current configuration into QP data over the variables
``v = [x_dot (3n); s (n_extra)]`` (``s`` are slack variables, used by :class:`SparseRate`):

.. math::

    \min_v \tfrac12 v^T P v + q^T v \quad \text{s.t. } G_{extra} v \le h_{extra}

Costs are scaled by 1/2 relative to the paper's (same minimiser). Where a cost is not
strictly convex in ``x_dot`` (eq. 14's null space holds the rigid motions and the flexes
of R; the L1 cost is linear) a small regularisation ``eps/2 ||x_dot||^2`` is added: among
the motions of equal cost it picks the one of least vertex speed, and makes the KKT matrix
of the step non-singular. ``eps`` is dimensionless (R's entries are unit direction
components) and defaults to :data:`DEFAULT_EPS`.

A new objective only needs a ``name`` and a ``qp_data(robot, positions, R)`` method
returning :class:`ObjectiveData` (the :class:`Objective` protocol).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp

from .errors import InputError
from .kinematics import lengths
from .model import Robot
from .step.structure import static_for

__all__ = [
    "DEFAULT_EPS",
    "Formation",
    "MinRate",
    "Objective",
    "ObjectiveData",
    "SparseRate",
    "Tracking",
    "formation_velocity",
]

#: Regularisation weight of ``||x_dot||^2`` relative to ``||R x_dot||^2`` (both of order 1):
#: small enough to change an actuator rate of 1 m/s by ~1e-6 m/s, large enough to keep the
#: KKT matrix's condition number near 1e6.
DEFAULT_EPS = 1e-6


@dataclass(frozen=True)
class ObjectiveData:
    """QP data of an objective over ``v = [x_dot; s]``.

    Attributes
    ----------
    P : csr_matrix (3n + n_extra, 3n + n_extra)
        Symmetric positive definite (after regularisation).
    q : ndarray (3n + n_extra,)
    n_extra : int
        Number of slack variables appended after x_dot.
    G_extra, h_extra : csr_matrix (r, 3n + n_extra), ndarray (r,)
        Rows ``G_extra v <= h_extra`` that define the slacks (none for most objectives).
    """

    P: sp.csr_matrix
    q: np.ndarray
    n_extra: int = 0
    G_extra: sp.csr_matrix | None = None
    h_extra: np.ndarray | None = None

    @property
    def n_vars(self) -> int:
        return int(self.q.shape[0])

    @property
    def simple(self) -> bool:
        """No slacks and no extra rows: the step may use its factorised fast path."""
        return self.n_extra == 0 and (self.G_extra is None or self.G_extra.shape[0] == 0)


@runtime_checkable
class Objective(Protocol):
    """What :func:`larkit.step.next_config` needs from an objective."""

    name: str

    def qp_data(self, robot: Robot, positions: np.ndarray, R: sp.csr_matrix) -> ObjectiveData: ...


def _check_eps(eps: float, who: str) -> None:
    if not (np.isfinite(eps) and eps > 0):
        raise InputError(f"{who}: eps must be a positive number, got {eps!r}")


@dataclass(frozen=True)
class MinRate:
    """Eq. 14: least actuator rates, ``||L_dot||^2 = ||R x_dot||^2`` (+ ``eps ||x_dot||^2``)."""

    eps: float = DEFAULT_EPS
    name: str = field(default="min-rate", init=False)

    def __post_init__(self) -> None:
        _check_eps(self.eps, "MinRate")

    def qp_data(self, robot: Robot, positions: np.ndarray, R: sp.csr_matrix) -> ObjectiveData:
        N = R.shape[1]
        st = static_for(robot.edges, robot.n_vertices)
        if isinstance(R, sp.csr_matrix) and st.matches(R):  # cached per-graph pattern of P
            return ObjectiveData(st.gram(R, self.eps), np.zeros(N))
        return ObjectiveData(_gram_plus_eps(R, self.eps), np.zeros(N))


def _gram_plus_eps(R: sp.csr_matrix, eps: float) -> sp.csr_matrix:
    """``R^T R + eps I`` assembled in one pass from R's rows (each row: ``+-u`` in the
    columns of two vertices, so ``R^T R`` is a sum of 3x3 blocks ``+-u u^T``); faster than
    a sparse product and a sparse sum, and the same matrix (tested)."""
    m, N = R.shape
    if R.nnz != 6 * m or not np.all(np.diff(R.indptr) == 6):
        return (R.T @ R + eps * sp.identity(N, format="csr")).tocsr()  # not a rigidity matrix
    cols = R.indices.reshape(m, 6)
    vals = R.data.reshape(m, 6)
    rows_b = np.broadcast_to(cols[:, :, None], (m, 6, 6))
    cols_b = np.broadcast_to(cols[:, None, :], (m, 6, 6))
    outer = vals[:, :, None] * vals[:, None, :]
    diag = np.arange(N)
    r = np.concatenate([rows_b.ravel(), diag])
    c = np.concatenate([cols_b.ravel(), diag])
    v = np.concatenate([outer.ravel(), np.full(N, eps)])
    P = sp.csr_matrix((v, (r, c)), shape=(N, N))
    P.sum_duplicates()
    return P


@dataclass(frozen=True)
class SparseRate:
    r"""The L1 variant of eq. 14: ``||R x_dot||_1``, sparse actuator commands.

    Posed with one slack per actuator, ``-s <= R x_dot <= s``, minimising ``sum(s)`` plus
    ``eps/2 (||x_dot||^2 + ||s||^2)`` (which makes the LP a strictly convex QP and picks the
    least-speed optimum when the LP's is not unique).
    """

    eps: float = DEFAULT_EPS
    name: str = field(default="sparse-rate", init=False)

    def __post_init__(self) -> None:
        _check_eps(self.eps, "SparseRate")

    def qp_data(self, robot: Robot, positions: np.ndarray, R: sp.csr_matrix) -> ObjectiveData:
        m, N = R.shape
        P = self.eps * sp.identity(N + m, format="csr")
        q = np.concatenate([np.zeros(N), np.ones(m)])
        I = sp.identity(m, format="csr")
        G = sp.bmat([[R, -I], [-R, -I]], format="csr")
        return ObjectiveData(P, q, m, G, np.zeros(2 * m))


def formation_velocity(positions: np.ndarray, edges: np.ndarray, nominal_length: float | np.ndarray) -> np.ndarray:
    r"""The formation controller of eq. 15 as a velocity ``(3n,)``.

    .. math:: \dot p_i = \sum_{j \in N_i} (\|p_j - p_i\| - l_n) \frac{p_j - p_i}{\|p_j - p_i\|}
              = -(L \otimes I_3)\,x - d

    with the graph Laplacian L and ``d_i = sum_j l_n (p_j - p_i) / ||p_j - p_i||`` (eq. 16).
    The paper writes ``x_dot = -L x + d``; with eq. 16's ``d`` eq. 15 gives ``-L x - d``
    (a sign slip in the paper): we implement eq. 15, whose behaviour is the intended one
    (an actuator longer than ``l_n`` is shortened).
    """
    ln = np.broadcast_to(np.asarray(nominal_length, dtype=np.float64), (edges.shape[0],))
    i, j = edges[:, 0], edges[:, 1]
    diff = positions[j] - positions[i]  # p_j - p_i
    L = lengths(positions, edges)
    f = ((L - ln) / L)[:, None] * diff  # pull on i towards j when longer than l_n
    v = np.zeros_like(positions)
    np.add.at(v, i, f)
    np.add.at(v, j, -f)
    return v.reshape(-1)


@dataclass(frozen=True)
class Formation:
    """Eq. 15-17: keep actuators near a nominal length, ``||x_dot - u_formation(x)||^2``.

    ``u_formation`` is :func:`formation_velocity` scaled by ``gain`` (1/s).

    Parameters
    ----------
    nominal_length : float or ndarray (m,)
        ``l_n`` (m).
    gain : float
        Scales the formation velocity (1/s); the paper uses 1.
    """

    nominal_length: float | np.ndarray
    gain: float = 1.0
    name: str = field(default="formation", init=False)

    def __post_init__(self) -> None:
        ln = np.asarray(self.nominal_length, dtype=np.float64)
        if not np.all(np.isfinite(ln)) or np.any(ln <= 0):
            raise InputError(f"Formation: nominal_length must be positive and finite, got {self.nominal_length!r}")
        if not (np.isfinite(self.gain) and self.gain > 0):
            raise InputError(f"Formation: gain must be a positive number, got {self.gain!r}")

    def qp_data(self, robot: Robot, positions: np.ndarray, R: sp.csr_matrix) -> ObjectiveData:
        ln = np.asarray(self.nominal_length, dtype=np.float64)
        if ln.ndim and ln.shape != (robot.n_edges,):
            raise InputError(f"Formation: nominal_length has shape {ln.shape}, expected ({robot.n_edges},)")
        u = self.gain * formation_velocity(positions, robot.edges, ln)
        N = u.shape[0]
        return ObjectiveData(sp.identity(N, format="csr"), -u)


@dataclass(frozen=True)
class Tracking:
    """Eq. 23: follow a desired vertex velocity, ``||x_dot* - x_dot||^2``.

    Parameters
    ----------
    x_dot_star : ndarray (3n,) or (n, 3)
        Desired vertex velocity (m/s), e.g. the morphing descent direction ``-grad E``.
    """

    x_dot_star: np.ndarray
    name: str = field(default="tracking", init=False)

    def __post_init__(self) -> None:
        v = np.asarray(self.x_dot_star, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(v)):
            raise InputError(f"Tracking: x_dot_star[{int(np.flatnonzero(~np.isfinite(v))[0])}] is not finite")
        object.__setattr__(self, "x_dot_star", v)

    def qp_data(self, robot: Robot, positions: np.ndarray, R: sp.csr_matrix) -> ObjectiveData:
        N = R.shape[1]
        if self.x_dot_star.shape != (N,):
            raise InputError(f"Tracking: x_dot_star has {self.x_dot_star.size} values, expected {N} (3 per vertex)")
        return ObjectiveData(sp.identity(N, format="csr"), -self.x_dot_star.copy())
