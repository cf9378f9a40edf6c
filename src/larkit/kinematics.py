"""Differential kinematics of the paper's section III (eq. 1, 4-11).

State ordering is vertex-major: ``x = positions.reshape(-1)``, so the velocity of
vertex ``i`` is ``x_dot[3*i:3*i+3]``. The paper stacks coordinates instead
(``[p1x..pnx, p1y.., p1z..]``); :func:`paper_order` gives that permutation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, overload

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from .errors import InputError
from .tolerances import TOL

__all__ = [
    "ForwardSolution",
    "H_matrix",
    "MasterSlaveSplit",
    "centre_of_mass",
    "com_matrix",
    "contact_matrix",
    "edge_laplacian",
    "forward_kinematics",
    "lengths",
    "master_slave_split",
    "paper_order",
    "rigid_motion_contacts",
    "rigidity_matrix",
    "trivial_motions",
]


def lengths(positions: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Actuator lengths ``L_k = ||p_i - p_j||`` (eq. 3), shape ``(m,)``, metres."""
    d = positions[edges[:, 0]] - positions[edges[:, 1]]
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def edge_laplacian(n_vertices: int, edge: tuple[int, int] | np.ndarray) -> sp.csr_matrix:
    """The partial Laplacian ``L_k (x) I_3`` of eq. 1, ``(3n, 3n)``, so ``L_k^2 = x^T Q x``."""
    i, j = int(edge[0]), int(edge[1])
    lap = sp.coo_matrix(([1.0, 1.0, -1.0, -1.0], ([i, j, i, j], [i, j, j, i])), shape=(n_vertices, n_vertices))
    return sp.kron(lap, sp.identity(3), format="csr")


@overload
def rigidity_matrix(positions: np.ndarray, edges: np.ndarray, *, dense: Literal[False] = ...) -> sp.csr_matrix: ...
@overload
def rigidity_matrix(positions: np.ndarray, edges: np.ndarray, *, dense: Literal[True]) -> np.ndarray: ...
def rigidity_matrix(positions: np.ndarray, edges: np.ndarray, *, dense: bool = False) -> sp.csr_matrix | np.ndarray:
    """The scaled rigidity matrix R(x) of eq. 5: ``L_dot = R x_dot``.

    Row ``k`` for the actuator ``(i, j)`` holds ``(p_i - p_j) / L_k`` in the columns of
    vertex ``i`` and its negative in those of vertex ``j``.

    Returns
    -------
    R : scipy.sparse.csr_matrix or ndarray, shape (m, 3n)
    """
    n = positions.shape[0]
    m = edges.shape[0]
    diff = positions[edges[:, 0]] - positions[edges[:, 1]]
    length = np.sqrt(np.einsum("ij,ij->i", diff, diff))
    if np.any(length <= 0):
        k = int(np.flatnonzero(length <= 0)[0])
        raise InputError(f"actuator {k} ({edges[k, 0]}-{edges[k, 1]}) has zero length: R(x) is undefined")
    unit = diff / length[:, None]
    rows = np.repeat(np.arange(m), 6)
    cols = np.concatenate([3 * edges[:, :1] + np.arange(3), 3 * edges[:, 1:] + np.arange(3)], axis=1).ravel()
    vals = np.concatenate([unit, -unit], axis=1).ravel()
    R = sp.csr_matrix((vals, (rows, cols)), shape=(m, 3 * n))
    return R.toarray() if dense else R


def com_matrix(masses: np.ndarray) -> sp.csr_matrix:
    """The centre-of-mass matrix M of eq. 11, ``(3, 3n)``: ``x_com = M x``."""
    w = np.asarray(masses, dtype=np.float64) / np.sum(masses)
    return sp.kron(w[None, :], sp.identity(3), format="csr")


def centre_of_mass(positions: np.ndarray, masses: np.ndarray) -> np.ndarray:
    """Centre of mass ``(3,)`` of point masses at the vertices."""
    return np.asarray(masses) @ positions / np.sum(masses)


def contact_matrix(n_vertices: int, vertices: np.ndarray, coords: str | list[str] = "xyz") -> sp.csr_matrix:
    """Contact rows C (eq. 6): each row holds one coordinate of one vertex, ``F_dot = C x_dot``.

    Parameters
    ----------
    vertices : array of int, shape (c,)
        The vertices held.
    coords : str or list of str
        The coordinates held: one string for all vertices (``"xyz"``, ``"z"``), or one
        string per vertex.
    """
    vertices = np.asarray(vertices, dtype=np.int64).reshape(-1)
    per_vertex = [coords] * len(vertices) if isinstance(coords, str) else list(coords)
    if len(per_vertex) != len(vertices):
        raise InputError("contact_matrix: give one coordinate string per vertex")
    cols = []
    for v, cs in zip(vertices, per_vertex, strict=True):
        if not 0 <= v < n_vertices:
            raise InputError(f"contact vertex {v} does not exist (there are {n_vertices} vertices)")
        for c in cs:
            if c not in "xyz":
                raise InputError(f"contact coordinate {c!r}: expected x, y or z")
            cols.append(3 * int(v) + "xyz".index(c))
    r = len(cols)
    return sp.csr_matrix((np.ones(r), (np.arange(r), np.asarray(cols, dtype=np.int64))), shape=(r, 3 * n_vertices))


def trivial_motions(positions: np.ndarray) -> np.ndarray:
    """Orthonormal basis ``(3n, k)`` of the rigid-body velocities at ``positions`` (k = 6, 5 if collinear)."""
    n = len(positions)
    c = positions - positions.mean(axis=0)
    cols = []
    for a in range(3):
        t = np.zeros((n, 3))
        t[:, a] = 1.0
        cols.append(t.reshape(-1))
    for a in range(3):
        w = np.zeros(3)
        w[a] = 1.0
        cols.append(np.cross(w, c).reshape(-1))
    Q, s, _ = scipy.linalg.svd(np.stack(cols, axis=1), full_matrices=False)
    return Q[:, s > 1e-10 * max(1.0, s[0])]


def rigid_motion_contacts(positions: np.ndarray, candidates: np.ndarray | None = None) -> tuple[np.ndarray, list[str]]:
    """Six contact rows that remove exactly the rigid-body motion (the minimal set of Prop. 1).

    Picks, by QR with column pivoting, the six coordinates among the ``candidates``
    vertices (all by default) along which the rigid motions are best conditioned, so
    that ``C`` is independent of R. Returns ``(vertices, coords)`` for
    :func:`contact_matrix`.
    """
    n = len(positions)
    cand = np.arange(n) if candidates is None else np.asarray(candidates, dtype=np.int64)
    T = trivial_motions(positions)
    cols = (3 * cand[:, None] + np.arange(3)).reshape(-1)
    _, _, piv = scipy.linalg.qr(T[cols].T, mode="economic", pivoting=True)
    chosen = np.sort(cols[piv[: T.shape[1]]])
    verts = np.unique(chosen // 3)
    coords = ["".join("xyz"[c % 3] for c in chosen if c // 3 == v) for v in verts]
    return verts, coords


def H_matrix(R: sp.spmatrix | np.ndarray, C: sp.spmatrix | np.ndarray) -> sp.csr_matrix:
    """``H = [R; C]`` of eq. 6."""
    return sp.vstack([sp.csr_matrix(R), sp.csr_matrix(C)], format="csr")


def paper_order(n_vertices: int) -> np.ndarray:
    """Permutation ``p`` with ``x_paper = x[p]`` (coordinate-major order of section II)."""
    return (3 * np.arange(n_vertices)[None, :] + np.arange(3)[:, None]).reshape(-1)


@dataclass(frozen=True)
class ForwardSolution:
    """``x_dot`` for commanded rates, with how far the command was from realisable.

    Attributes
    ----------
    x_dot : ndarray (3n,)
        Least-squares (and among those, least-norm) solution of ``H x_dot = [L_dot; F_dot]``.
    residual : float
        ``||H x_dot - [L_dot; F_dot]||``: zero (to round-off) when the command is
        realisable (eq. 10 holds), positive when an over-constrained robot was asked for
        inconsistent rates.
    realisable : bool
    unique : bool
        Whether H has full column rank, so x_dot is determined by the command (eq. 7).
    """

    x_dot: np.ndarray
    residual: float
    realisable: bool
    unique: bool


def forward_kinematics(
    R: sp.spmatrix | np.ndarray,
    C: sp.spmatrix | np.ndarray,
    L_dot: np.ndarray,
    F_dot: np.ndarray | None = None,
) -> ForwardSolution:
    """Vertex velocities from commanded actuator rates (eq. 7, and eq. 9-10 when over-constrained)."""
    H = H_matrix(R, C).toarray()
    rhs = np.concatenate(
        [np.asarray(L_dot, float), np.zeros(C.shape[0]) if F_dot is None else np.asarray(F_dot, float)]
    )
    if rhs.shape[0] != H.shape[0]:
        raise InputError(f"forward_kinematics: expected {H.shape[0]} rates, got {rhs.shape[0]}")
    U, s, Vt = scipy.linalg.svd(H, full_matrices=False)
    tol = TOL.rank_rtol * max(H.shape) * (s[0] if s.size else 0.0)
    r = int(np.sum(s > tol))
    x_dot = Vt[:r].T @ ((U[:, :r].T @ rhs) / s[:r])
    residual = float(np.linalg.norm(H @ x_dot - rhs))
    scale = max(1.0, float(np.linalg.norm(rhs)))
    return ForwardSolution(x_dot, residual, residual <= 1e-9 * scale, r == H.shape[1])


@dataclass(frozen=True)
class MasterSlaveSplit:
    """The master/slave partition of an over-constrained H (eq. 8-10).

    Attributes
    ----------
    master : ndarray of int
        Rows of H (actuators first, then contact rows) that may be commanded freely;
        ``H[master]`` is square-or-tall of full column rank when the framework is
        infinitesimally rigid and held.
    slave : ndarray of int
        Rows whose rates follow from the masters'.
    U2 : ndarray (rows, k)
        Basis of the left null space of H: every realisable command satisfies
        ``U2.T @ [L_dot; F_dot] = 0`` (eq. 8, bottom rows).
    slave_from_master : ndarray (len(slave), len(master))
        ``rates[slave] = slave_from_master @ rates[master]`` for any realisable command.
    """

    master: np.ndarray
    slave: np.ndarray
    U2: np.ndarray
    slave_from_master: np.ndarray

    def is_realisable(self, rates: np.ndarray, rtol: float = 1e-9) -> bool:
        """Whether ``[L_dot; F_dot]`` satisfies eq. 10."""
        rates = np.asarray(rates, dtype=float)
        return bool(np.linalg.norm(self.U2.T @ rates) <= rtol * max(1.0, float(np.linalg.norm(rates))))

    def complete(self, master_rates: np.ndarray) -> np.ndarray:
        """All rates ``[L_dot; F_dot]`` from the masters' rates."""
        out = np.zeros(len(self.master) + len(self.slave))
        out[self.master] = master_rates
        out[self.slave] = self.slave_from_master @ np.asarray(master_rates, dtype=float)
        return out


def master_slave_split(H: sp.spmatrix | np.ndarray) -> MasterSlaveSplit:
    """Choose master rows of H by QR with column pivoting on ``H^T`` (eq. 9-10).

    The first ``rank`` pivots are linearly independent rows of H, chosen greedily for
    conditioning; the others are slaves. Which rows are masters is partly a choice (the
    paper says so); pivoting makes it a well-conditioned one.
    """
    Hd = sp.csr_matrix(H).toarray()
    U, s, _ = scipy.linalg.svd(Hd, full_matrices=True)
    tol = TOL.rank_rtol * max(Hd.shape) * (s[0] if s.size else 0.0)
    r = int(np.sum(s > tol))
    U2 = U[:, r:]
    _, _, piv = scipy.linalg.qr(Hd.T, mode="economic", pivoting=True)
    master = np.sort(piv[:r])
    slave = np.sort(piv[r:])
    # Rows of H: H_s = T H_m, with T solving T H_m = H_s in least squares (exact when rank is r).
    Hm, Hs = Hd[master], Hd[slave]
    T = np.linalg.lstsq(Hm.T, Hs.T, rcond=None)[0].T if len(slave) else np.zeros((0, r))
    return MasterSlaveSplit(master, slave, U2, T)
