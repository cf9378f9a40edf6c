r"""The smallest singular value of H = [R; C] and its derivative along a motion (issue 10.4).

As a framework approaches a configuration where it loses infinitesimal rigidity,
``sigma_min(H)`` falls to zero and ``x_dot = H^+ [L_dot; F_dot]`` blows up. With
``H v = sigma u`` (unit singular vectors of a simple singular value),
``d sigma = u^T dH v``. Only R depends on x: its row k for the actuator ``(i, j)`` is
``n_k^T (dp_i - dp_j)`` with ``n_k = (p_i - p_j) / L_k``, and
``dn_k = (I - n_k n_k^T)(dp_i - dp_j) / L_k``, so

.. math::

    \frac{\partial \sigma}{\partial p_i} = \sum_{k \ni i} \pm u_k \,
        \frac{(I - n_k n_k^T)(v_i - v_j)}{L_k}

(``+`` for the first vertex of the actuator, ``-`` for the second).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["held_rows", "sigma_min", "sigma_min_gradient", "singular_value_floor"]

#: Dense SVD up to this many columns; above it, shift-invert Lanczos on H^T H.
DENSE_SVD_MAX = 1500


def held_rows(A_eq: sp.csr_matrix | None, n_state: int) -> sp.csr_matrix:
    """The rows of ``A_eq`` that hold one coordinate (one non-zero): the contact rows C."""
    if A_eq is None or A_eq.shape[0] == 0:
        return sp.csr_matrix((0, n_state))
    A = sp.csr_matrix(A_eq)
    nnz = np.diff(A.indptr)
    return A[np.flatnonzero(nnz == 1)]


def sigma_min(H: sp.csr_matrix) -> tuple[float, np.ndarray, np.ndarray]:
    """``(sigma, u, v)``: smallest singular value of H (rows >= columns assumed) and its vectors.

    Returns ``sigma = 0`` with a null vector when H has fewer rows than columns.
    """
    rows, cols = H.shape
    if cols <= DENSE_SVD_MAX or rows < cols:
        U, s, Vt = scipy.linalg.svd(H.toarray(), full_matrices=True)
        if rows < cols:
            return 0.0, np.zeros(rows), Vt[-1]
        return float(s[-1]), U[:, cols - 1], Vt[cols - 1]
    HtH = (H.T @ H).tocsc()
    vals, vecs = spla.eigsh(HtH, k=1, sigma=-1e-12, which="LM")
    lam = max(float(vals[0]), 0.0)
    v = vecs[:, 0]
    s = np.sqrt(lam)
    Hv = H @ v
    u = Hv / s if s > 0 else Hv
    return float(s), u, v


def sigma_min_gradient(positions: np.ndarray, edges: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``d sigma / dx`` ``(3n,)`` from the singular vectors (``u`` over R's rows first)."""
    i, j = edges[:, 0], edges[:, 1]
    d = positions[i] - positions[j]
    L = np.linalg.norm(d, axis=1)
    nk = d / L[:, None]
    V = v.reshape(-1, 3)
    dv = V[i] - V[j]
    w = (dv - np.einsum("ij,ij->i", nk, dv)[:, None] * nk) / L[:, None]
    f = u[: edges.shape[0], None] * w
    g = np.zeros_like(positions)
    np.add.at(g, i, f)
    np.add.at(g, j, -f)
    return g.reshape(-1)


def singular_value_floor(
    positions: np.ndarray,
    edges: np.ndarray,
    R: sp.csr_matrix,
    A_eq: sp.csr_matrix,
    floor: float,
    keep: bool,
    messages: list[str],
) -> tuple[float, tuple[sp.csr_matrix, np.ndarray] | None]:
    """``sigma_min(H)`` of ``H = [R; held rows of A_eq]`` at the start and, when ``keep``, its cut.

    Parameters
    ----------
    positions : ndarray (n, 3), metres
    edges : ndarray (m, 2) int
    R : scipy.sparse.csr_matrix (m, 3n)
        The rigidity matrix at ``positions`` (eq. 5).
    A_eq : scipy.sparse.csr_matrix (p, 3n)
    floor : float
        ``StepOptions.min_singular_value``; below it a note goes to ``messages``.
    keep : bool
        Also return the linearised constraint ``sigma + grad sigma . (x' - x) >= floor``
        as ``(J (1, 3n), c (1,))`` for :meth:`larkit.step.cuts.Cuts.add`.
    messages : list of str
    """
    N = 3 * positions.shape[0]
    H = sp.vstack([R, held_rows(A_eq, N)], format="csr")
    sig, u, v = sigma_min(H)
    if sig < floor:
        messages.append(
            f"sigma_min(H) = {sig:.3g} is below {floor:g}: the framework is close to losing infinitesimal rigidity"
        )
    if not keep:
        return sig, None
    g = sigma_min_gradient(positions, edges, u, v)
    return sig, (sp.csr_matrix(g[None, :]), np.array([floor - sig + g @ positions.reshape(-1)]))
