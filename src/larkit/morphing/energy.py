r"""The Hoppe-style morphing energy of paper §V-B (eq. 18-22) and its descent direction.

For fixed barycentric coordinates B (eq. 21) the energy is the quadratic

.. math::

    E(x) = \|B x - q\|^2 + \|S x\|^2,
    \qquad \nabla E = 2 B^T (B x - q) + 2 S^T S x                     \quad (22)

with ``S = sqrt(kappa) (D (x) I_3)``, ``D`` the ``(m, n)`` edge-vertex incidence matrix, so
that ``||S x||^2 = kappa * sum_{(i,j) in E} ||p_j - p_i||^2`` (eq. 20). The paper writes the
spring term as ``sum kappa ||p_j - p_i|| = ||S x||``, which mixes a sum of norms with a
norm; we implement the quadratic form, as in Hoppe's mesh optimisation (zero rest length,
weight kappa per squared length), which is what makes eq. 22 a linear least-squares
problem. ``E_dist = ||B x - q||^2`` equals eq. 19 when B holds the closest points, and its
gradient ``2 B^T (B x - q)`` is also the gradient of eq. 19 itself wherever each closest
face is unique (the envelope theorem: the optimal b_i is stationary).

The descent direction is ``x_dot* = -gain * grad E / (L dt)`` with ``L`` the Gershgorin
bound on the largest eigenvalue of the Hessian ``2 (B^T B + S^T S)``: a step ``dt x_dot*``
is then plain gradient descent with step size ``gain / L``, which decreases E for fixed B
whenever ``0 < gain < 2`` (see ``docs/morphing.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import InputError

__all__ = ["EnergyTerms", "descent_direction", "energy", "gershgorin_bound", "spring_matrix"]


def spring_matrix(edges: np.ndarray, n_vertices: int, kappa: float) -> sp.csr_matrix:
    """The spring matrix S of eq. 20, ``(3m, 3n)``: row ``3e + c`` is ``sqrt(kappa) (p_j - p_i)_c``.

    Parameters
    ----------
    edges : ndarray, shape (m, 2), int
        Actuator ``e`` joins vertices ``i = edges[e, 0]`` and ``j = edges[e, 1]``.
    n_vertices : int
    kappa : float
        Spring weight, >= 0 (dimensionless: it weighs squared lengths against squared
        distances).

    Returns
    -------
    S : scipy.sparse.csr_matrix, shape (3m, 3n)
    """
    if not (np.isfinite(kappa) and kappa >= 0):
        raise InputError(f"--kappa: must be a number >= 0, got {kappa!r}")
    E = np.asarray(edges, dtype=np.int64)
    m = len(E)
    w = np.sqrt(float(kappa))
    c = np.arange(3)
    rows = np.repeat(np.arange(3 * m), 2)
    cols = np.stack([3 * E[:, 1:2] + c, 3 * E[:, 0:1] + c], axis=2).reshape(-1)  # (m, 3, 2): j then i
    vals = np.tile([w, -w], 3 * m)
    return sp.csr_matrix((vals, (rows, cols)), shape=(3 * m, 3 * n_vertices))


@dataclass(frozen=True)
class EnergyTerms:
    """Energy of eq. 22 at one configuration.

    Attributes
    ----------
    total, dist, spring : float
        ``E``, ``||B x - q||^2`` and ``||S x||^2`` (m^2).
    gradient : ndarray, shape (3n,)
        ``grad E`` (m), vertex-major.
    """

    total: float
    dist: float
    spring: float
    gradient: np.ndarray


def energy(x: np.ndarray, B: sp.csr_matrix, q: np.ndarray, S: sp.csr_matrix) -> EnergyTerms:
    """Energy and gradient of eq. 22 for fixed B.

    Parameters
    ----------
    x : ndarray, shape (3n,)
        Vertex-major state (m).
    B : scipy.sparse matrix, shape (3k, 3n)
        From :func:`larkit.morphing.projection.B_matrix`.
    q : ndarray, shape (k, 3) or (3k,)
        Target points (m).
    S : scipy.sparse matrix, shape (3m, 3n)
        From :func:`spring_matrix`.

    Returns
    -------
    EnergyTerms
    """
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    r = B @ x - np.asarray(q, dtype=np.float64).reshape(-1)
    s = S @ x
    grad = 2.0 * (B.T @ r) + 2.0 * (S.T @ s)
    e_dist = float(r @ r)
    e_spring = float(s @ s)
    return EnergyTerms(total=e_dist + e_spring, dist=e_dist, spring=e_spring, gradient=np.asarray(grad))


def energy_from_projection(
    positions: np.ndarray,
    target: np.ndarray,
    faces: np.ndarray,
    face: np.ndarray,
    bary: np.ndarray,
    closest: np.ndarray,
    S: sp.csr_matrix,
) -> tuple[EnergyTerms, np.ndarray]:
    """Eq. 22 without assembling B: the same energy and gradient by scatter-adds.

    ``B x = closest`` and ``B^T r`` adds ``b_ij r_i`` to vertex ``faces[face_i, j]``, so the
    data term needs three bincounts; also returns the column sums of ``B_v`` (for
    :func:`gershgorin_bound_from_colsum`).

    Parameters
    ----------
    positions : ndarray, shape (n, 3)
    target : ndarray, shape (k, 3)
    faces : ndarray, shape (f, 3)
    face, bary, closest : ndarray, shapes (k,), (k, 3), (k, 3)
        A :class:`~larkit.morphing.projection.Projection`'s fields.
    S : scipy.sparse matrix, shape (3m, 3n)

    Returns
    -------
    terms : EnergyTerms
    colsum : ndarray, shape (n,)
    """
    n = len(positions)
    r = closest - target
    idx = np.asarray(faces, dtype=np.int64)[face].reshape(-1)
    w = bary.reshape(-1)
    wr = (bary[:, :, None] * r[:, None, :]).reshape(-1, 3)
    g = np.empty((n, 3))
    for c in range(3):  # three coordinates
        g[:, c] = np.bincount(idx, weights=wr[:, c], minlength=n)
    x = positions.reshape(-1)
    s = S @ x
    grad = 2.0 * g.reshape(-1) + 2.0 * (S.T @ s)
    e_dist = float(np.einsum("ij,ij->", r, r))
    e_spring = float(s @ s)
    terms = EnergyTerms(total=e_dist + e_spring, dist=e_dist, spring=e_spring, gradient=np.asarray(grad))
    return terms, np.bincount(idx, weights=w, minlength=n)


def gershgorin_rows(colsum: np.ndarray, edges: np.ndarray, kappa: float) -> np.ndarray:
    """Per-vertex Gershgorin row bounds ``L_v = 2 (colsum_v + 2 kappa deg_v)`` ``(n,)``.

    ``D = diag(L_v) (x) I_3`` dominates the Hessian (``D - H`` is diagonally dominant with a
    nonnegative diagonal, hence positive semidefinite), so the scaled step
    ``-gain D^-1 grad E`` decreases E for fixed B whenever ``0 < gain < 2``.
    """
    deg = np.bincount(np.asarray(edges).reshape(-1), minlength=len(colsum))
    return np.asarray(2.0 * (colsum + 2.0 * kappa * deg), dtype=np.float64)


def gershgorin_bound_from_colsum(colsum: np.ndarray, edges: np.ndarray, kappa: float) -> float:
    """:func:`gershgorin_bound` from the column sums of ``B_v`` ``(n,)``."""
    return float(np.max(gershgorin_rows(colsum, edges, kappa))) or 1.0


def gershgorin_bound(Bv: sp.csr_matrix, edges: np.ndarray, n_vertices: int, kappa: float) -> float:
    """Upper bound ``L >= lambda_max(2 (B^T B + S^T S))`` by Gershgorin's theorem.

    ``B^T B = (B_v^T B_v) (x) I_3`` has nonnegative entries and its row ``v`` sums to the
    column sum of ``B_v`` (rows of ``B_v`` sum to one); ``S^T S = kappa Lap (x) I_3`` has
    row ``v`` absolute sum ``2 kappa deg(v)``. So ``L = 2 max_v (colsum_v + 2 kappa deg_v)``.

    Parameters
    ----------
    Bv : scipy.sparse matrix, shape (k, n)
        Per-vertex barycentric weights (:func:`~larkit.morphing.projection.barycentric_matrix`).
    edges : ndarray, shape (m, 2)
    n_vertices : int
    kappa : float

    Returns
    -------
    L : float, > 0
    """
    colsum = np.zeros(n_vertices)
    colsum[: Bv.shape[1]] = np.asarray(Bv.sum(axis=0)).reshape(-1)
    return gershgorin_bound_from_colsum(colsum, edges, kappa)


def descent_direction(
    gradient: np.ndarray, L: float | np.ndarray, dt: float, *, gain: float = 1.0, max_move: float | None = None
) -> np.ndarray:
    """The desired velocity ``x_dot* = -gain grad E / (L dt)`` of eq. 22, optionally capped.

    Parameters
    ----------
    gradient : ndarray, shape (3n,)
    L : float or ndarray, shape (n,)
        Bound on the Hessian's largest eigenvalue (:func:`gershgorin_bound`): the paper's
        gradient direction; or per-vertex row bounds (:func:`gershgorin_rows`): a diagonally
        scaled descent direction (vertices without any weight, ``L_v = 0``, have a zero
        gradient and do not move).
    dt : float
        Time step (s): ``dt x_dot*`` is the gradient step ``-gain grad E / L`` (m).
    gain : float
        Fraction of the safe step ``1 / L``; descent for fixed B when ``0 < gain < 2``.
    max_move : float, optional
        Largest displacement of any vertex in one step (m): the whole direction is scaled
        down when one vertex would move further (keeps the linearisations of Algorithm 1
        accurate early in a morph, when the target is far).

    Returns
    -------
    x_dot_star : ndarray, shape (3n,), m/s
    """
    g = np.asarray(gradient, dtype=np.float64)
    if np.ndim(L) == 0:
        v = -gain * g / (float(L) * dt)  # type: ignore[arg-type]
    else:
        Lv = np.repeat(np.asarray(L, dtype=np.float64), 3)
        v = np.where(Lv > 0, -gain * g / (np.where(Lv > 0, Lv, 1.0) * dt), 0.0)
    if max_move is not None:
        step = float(np.sqrt(np.max(np.sum((dt * v).reshape(-1, 3) ** 2, axis=1))))
        if step > max_move:
            v *= max_move / step
    return v
