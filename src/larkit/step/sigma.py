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

The same formula gives the derivative of the robot's own rigidity, the (3n-6)-th singular
value of R alone (issue 21): it does not depend on the contacts, so it means something for
morphs (no held rows) and is unchanged by a roll (a rigid motion), while sigma(H) jumps
when a roll changes the contact rows; :func:`frame_sigmas` gives both at a frame.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..tolerances import TOL

__all__ = [
    "frame_sigmas",
    "held_rows",
    "rigidity_sigma",
    "sigma_cuts",
    "sigma_min",
    "sigma_min_gradient",
    "singular_value_floor",
]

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


def _trivial_basis(positions: np.ndarray) -> np.ndarray:
    """Orthonormal basis ``(3n, 6)`` of the rigid motions (3 translations, 3 rotations) at ``positions``."""
    n = positions.shape[0]
    c = positions - positions.mean(axis=0)
    T = np.zeros((3 * n, 6))
    for a in range(3):
        T[a::3, a] = 1.0
        e = np.zeros(3)
        e[a] = 1.0
        T[:, 3 + a] = np.cross(e, c).reshape(-1)
    Q, _ = np.linalg.qr(T)
    return Q


def rigidity_sigma(positions: np.ndarray, R: sp.csr_matrix) -> tuple[float, np.ndarray, np.ndarray]:
    """``(sigma, u, v)``: the (3n-6)-th singular value of R (eq. 5) and its singular vectors.

    The robot's own rigidity: zero exactly when the free framework has a non-trivial flex.
    ``sigma = 0`` with a flex when R has fewer than 3n-6 rows. Dense SVD up to
    ``DENSE_SVD_MAX`` columns; above it, the smallest eigenpair of ``R^T R + c T T^T``
    (``T`` the rigid motions, ``c = 2 max degree + 1`` above ``||R||^2`` for unit rows).
    """
    m, N = R.shape
    k = N - 6  # index (from 0) after the 3n-6 largest: the (3n-6)-th is s[k - 1]
    if m < k:
        U, s, Vt = scipy.linalg.svd(R.toarray(), full_matrices=True)
        return 0.0, np.zeros(m), Vt[-1]
    if N <= DENSE_SVD_MAX:
        U, s, Vt = scipy.linalg.svd(R.toarray(), full_matrices=False)
        return float(s[k - 1]), U[:, k - 1], Vt[k - 1]
    T = _trivial_basis(positions)
    deg = np.bincount(R.indices // 3, minlength=N // 3).max()
    c = 2.0 * float(deg) + 1.0
    RtR = (R.T @ R).tocsc()
    op = spla.LinearOperator((N, N), matvec=lambda y: RtR @ y + c * (T @ (T.T @ y)), dtype=np.float64)
    vals, vecs = spla.eigsh(op, k=1, which="SA", tol=1e-10)
    v = vecs[:, 0]
    s_ = float(np.sqrt(max(float(vals[0]), 0.0)))
    Rv = R @ v
    return s_, (Rv / s_ if s_ > 0 else Rv), v


def frame_sigmas(
    positions: np.ndarray,
    R: sp.csr_matrix,
    held: sp.csr_matrix,
    edges: np.ndarray | None = None,
    cap: float = 0.0,
) -> tuple[float, float]:
    """``(sigma_min(H), sigma_R)`` at one frame: ``H = [R; held]`` (its contact rows) and R's (3n-6)-th.

    With ``edges`` (dense regime) through the cached Gram path of :mod:`.sigma_gram` with
    the guard's cluster ``cap``, so that the next step's start at this frame reuses it.
    """
    if edges is not None and _dense_regime(R, held):
        from .sigma_gram import low_triplets_both

        pairs_H, pairs_R = low_triplets_both(positions, edges, R, held, cap)
        return pairs_H[0][0], pairs_R[0][0]
    return sigma_min(sp.vstack([R, held], format="csr"))[0], rigidity_sigma(positions, R)[0]


def _dense_regime(R: sp.csr_matrix, held: sp.csr_matrix) -> bool:
    """Dense singular values apply: ``3n <= DENSE_SVD_MAX``, H and R tall enough for their sigmas."""
    m, N = R.shape
    return N <= DENSE_SVD_MAX and m + held.shape[0] >= N and m >= N - 6


def sigma_cuts(
    positions: np.ndarray,
    edges: np.ndarray,
    R: sp.csr_matrix,
    held: sp.csr_matrix,
    floor: float,
    which: str = "both",
) -> tuple[float, float, list[tuple[sp.csr_matrix, np.ndarray, str]]]:
    """Both sigmas at ``positions`` and their linearised cuts.

    Returns ``(sigma_H, sigma_R, cuts)`` with each cut ``(J (1, 3n), c (1,), label)`` meaning
    ``sigma(y) + grad sigma(y) . (x' - y) >= floor (1 + TOL.sigma_band)`` for
    :meth:`larkit.step.cuts.Cuts.add`. Every singular value within ``TOL.sigma_cluster``
    times the floor gets its own cut (dense path): the smallest singular value is not
    smooth where several cluster, and a cut on one alone lets the next fall through, so
    the step creeps at the floor (measured on pyramid34's S). ``which``: ``"both"``, or
    ``"below"`` (only when the sigma is already below ``floor``). Without held rows only
    sigma(R) is guarded and ``sigma_H`` is NaN.
    """
    x = positions.reshape(-1)
    cap = TOL.sigma_cluster * floor
    if _dense_regime(R, held):
        from .sigma_gram import low_triplets_both

        pairs_H, pairs_R = low_triplets_both(positions, edges, R, held, cap)
    else:
        pairs_H = [sigma_min(sp.vstack([R, held], format="csr"))]
        pairs_R = [rigidity_sigma(positions, R)]
    sH, sR = pairs_H[0][0], pairs_R[0][0]
    out = []
    target = floor * (1.0 + TOL.sigma_band)
    guarded = [(pairs_R, "rigidity of the robot: (3n-6)-th singular value of R")]
    if held.shape[0]:  # without held rows (a morph) H = R has the 6 rigid motions: only sigma(R) means anything
        guarded.insert(0, (pairs_H, "smallest singular value of H"))
    else:
        sH = float("nan")
    for pairs, label in guarded:
        if which == "below" and pairs[0][0] >= floor:
            continue
        for r, (sig, u, v) in enumerate(pairs):
            g = sigma_min_gradient(positions, edges, u, v)
            out.append(
                (sp.csr_matrix(g[None, :]), np.array([target - sig + g @ x]), label if r == 0 else f"{label} (+{r})")
            )
    return sH, sR, out
